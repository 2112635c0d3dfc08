"""TaskDistribution: variety, determinism, correlated profiles, the held-out region."""

import numpy as np
import pytest

from hhrc_suite.tasks import TaskDistribution, is_generous
from hhrc_suite.tasks.distribution import _logit


@pytest.fixture(scope="module")
def dist():
    return TaskDistribution.default()


def test_same_seed_same_tasks(dist):
    a = dist.sample_many(np.random.default_rng(3), 20)
    b = dist.sample_many(np.random.default_rng(3), 20)
    c = dist.sample_many(np.random.default_rng(4), 20)
    assert a == b
    assert [t.h1 for t in a] == [t.h1 for t in b]
    assert a != c


def test_every_listed_difference_varies(dist):
    tasks = dist.sample_many(np.random.default_rng(0), 200)
    assert len({frozenset(t.blocks) for t in tasks}) > 50  # colors
    assert len({sum(t.blocks.values()) for t in tasks}) > 5  # number of blocks
    assert {len(t.subgoals) for t in tasks} == {2, 3, 4}  # number of sub-goals
    assert len({t.order for t in tasks if len(t.subgoals) == 3}) == 6  # every order of 3
    needs = {tuple((nd.colors, nd.count) for nd in sg.needs) for t in tasks for sg in t.subgoals}
    assert len(needs) > 100  # requirements
    assert all(is_generous(t) for t in tasks)


def test_heldout_region_is_disjoint(dist):
    rng = np.random.default_rng(1)
    train = [dist.sample(rng, "train") for _ in range(300)]
    held = [dist.sample(rng, "heldout") for _ in range(100)]
    assert not any(dist.is_heldout_profile(t.h1) for t in train)
    assert all(dist.is_heldout_profile(t.h1) for t in held)
    lo, hi = dist.heldout_band
    d = [_logit(t.h1.drop_switch) - _logit(t.h1.drop_repeat) for t in train]
    assert min(d) < lo and max(d) > hi  # training covers both sides of the band
    with pytest.raises(ValueError, match="split"):
        dist.sample(rng, "validation")


def test_profiles_are_correlated_in_logit_space(dist):
    rng = np.random.default_rng(2)
    z = np.array([
        [_logit(p.drop_repeat), _logit(p.drop_switch)]
        for p in (dist.sample_profile(rng) for _ in range(2000))
    ])
    corr = np.corrcoef(z.T)[0, 1]
    assert corr < -0.5  # a full covariance (-0.8 before the clip and the held-out cut), not independent draws


def test_bad_distribution_parameters():
    with pytest.raises(ValueError, match="profile_cov"):
        TaskDistribution(profile_cov=((1.0, 2.0), (2.0, 1.0)))
    with pytest.raises(ValueError, match="max_subgoals"):
        TaskDistribution(max_subgoals=9)
