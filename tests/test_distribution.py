"""TaskDistribution: variety, determinism, correlated six-dimensional profiles, h2 traits, regions."""

import dataclasses

import numpy as np
import pytest

from hhrc_suite.tasks import TaskDistribution, is_generous
from hhrc_suite.tasks.distribution import _logit


@pytest.fixture(scope="module")
def dist():
    return TaskDistribution.named("hhrc-v1")


def test_same_seed_same_tasks(dist):
    a = dist.sample_many(np.random.default_rng(3), 20)
    b = dist.sample_many(np.random.default_rng(3), 20)
    c = dist.sample_many(np.random.default_rng(4), 20)
    assert a == b
    assert [t.h1 for t in a] == [t.h1 for t in b] and [t.h2 for t in a] == [t.h2 for t in b]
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
    assert all(t.h2.alt_order != t.order and 0.5 <= t.h2.loyalty <= 0.75 for t in tasks)  # h2 follows another order sometimes
    assert 0.75 < np.mean([bool(t.h2.disliked) for t in tasks]) < 0.98


def test_regions_are_disjoint_and_test_extrapolates(dist):
    rng = np.random.default_rng(1)
    split = {s: [dist.sample(rng, s) for _ in range(150)] for s in ("train", "validation", "test")}
    for name, tasks in split.items():
        assert all(dist.region(t.h1).split("-")[0] == name for t in tasks)
        assert all(t.meta["split"] == name for t in tasks)
    fatigue_train = max(t.h1.fatigue for t in split["train"])
    assert fatigue_train <= dist.fatigue_train_max
    extra = [t for t in split["test"] if t.meta["region"] == "test-extrapolation"]
    assert extra and all(t.h1.fatigue > fatigue_train for t in extra)  # outside the training support
    a = [dist.switch_aversion(t.h1) for t in split["train"]]
    assert max(a) <= dist.bands[0] < min(dist.switch_aversion(t.h1)
                                         for t in split["validation"])
    assert dist.sample(np.random.default_rng(5), "heldout") == dist.sample(np.random.default_rng(5), "test")
    with pytest.raises(ValueError, match="split"):
        dist.sample(rng, "dev")


def test_profiles_are_drawn_jointly_with_a_full_covariance(dist):
    rng = np.random.default_rng(2)
    profiles = [dist.sample_profile(rng) for _ in range(3000)]
    z = np.array([[_logit(p.drop_repeat), _logit(p.drop_switch), _logit(p.hesitate), p.fatigue,
                   _logit(p.mispass), p.confusion] for p in profiles])
    corr = np.corrcoef(z.T)
    # off-diagonal terms of the full covariance (weakened by the clip and the train region's cut)
    assert corr[0, 1] < -0.2 and corr[4, 5] < -0.2 and corr[2, 3] < -0.1 and corr[1, 4] > 0.2
    assert len({round(p.fatigue, 6) for p in profiles}) > 2000  # continuous, not a grid


def test_bad_distribution_parameters():
    with pytest.raises(ValueError, match="profile_corr"):
        TaskDistribution(profile_corr=tuple(tuple(2.0 if i != j else 1.0 for j in range(6)) for i in range(6)))
    with pytest.raises(ValueError, match="max_subgoals"):
        TaskDistribution(max_subgoals=9)
    with pytest.raises(ValueError, match="bands"):
        TaskDistribution(bands=(1.0, 0.5))


@pytest.mark.parametrize("overrides", [{}, {"min_subgoals": 4, "share_prob": 0.0, "horizon_extra": 0},
                                       {"min_subgoals": 1, "max_subgoals": 1, "spare_prob": 1.0},
                                       {"share_prob": 1.0, "profile_clip": (0.0, 0.95), "rate_clip": (-5.0, 5.0)}])
def test_sampled_tasks_pass_every_check_they_skip(overrides):
    """`sample` builds its specs and profiles without re-running their checks: every one must pass them,
    and equal the spec built (and checked) from its own JSON."""
    from hhrc_suite.tasks.spec import H1Profile, validate

    dist = TaskDistribution(**overrides)
    rng = np.random.default_rng(7)
    for split in ("train", "validation", "test"):
        for spec in dist.sample_many(rng, 150, split):
            validate(spec)
            checked = type(spec).from_dict(spec.to_dict())
            assert checked == spec and checked.to_json() == spec.to_json()
            assert H1Profile(**vars(spec.h1)) == spec.h1 and all(isinstance(v, float) for v in vars(spec.h1).values())
            assert spec.meta == {"split": split, "region": dist.region(spec.h1)}


def test_samplers_overrides_that_make_bad_tasks_still_fail_with_the_field():
    from hhrc_suite.tasks import TaskSpecError

    with pytest.raises(TaskSpecError, match="horizon"):
        TaskDistribution(horizon_factor=0.5, horizon_extra=0).sample(np.random.default_rng(0))
    with pytest.raises(TaskSpecError, match="h1.fatigue"):  # rates clipped beyond what a profile allows
        TaskDistribution(rate_clip=(-9.0, 9.0), profile_std=(1.0, 1.0, 0.5, 8.0, 0.5, 0.15)).sample_many(
            np.random.default_rng(0), 50)


def test_profile_draws_equal_profile_from_vector():
    """The sampler's rejection loop computes what `profile_from_vector` and `region` compute, float for float."""
    dist = TaskDistribution.named("hhrc-v1")
    chol, mean = np.linalg.cholesky(dist.profile_cov), np.array(dist.profile_mean)
    for split in ("train", "validation", "test"):
        rng, twin = np.random.default_rng(3), np.random.default_rng(3)
        for _ in range(200):
            profile = dist.sample_profile(rng, split)
            while True:
                expected = dist.profile_from_vector(mean + chol @ twin.standard_normal(6))
                if dist.region(expected).split("-")[0] == split:
                    break
            assert profile == expected


@pytest.mark.parametrize("name", ["hidden-aversion", "hidden-aversion-strong", "hidden-aversion-drops",
                                  "hidden-aversion-drops-hesitant", "hidden-aversion-fickle",
                                  "hidden-aversion-fickle-lenient", "hidden-aversion-fickle-capped"])
def test_hidden_aversion_bands_bound_the_magnitude_and_every_region_keeps_both_signs(name):
    dist = TaskDistribution.named(name)
    lo, hi = dist.bands
    rng = np.random.default_rng(6)
    for split, inside in (("train", lambda m: m <= lo), ("validation", lambda m: lo < m <= hi),
                          ("test", lambda m: m > hi)):
        profiles = [p for p in (dist.sample_profile(rng, split) for _ in range(200))
                    if p.fatigue <= dist.fatigue_train_max]  # the extrapolation part of test is any a
        a = np.array([dist.switch_aversion(p) for p in profiles])
        assert all(inside(m) for m in np.abs(a)), split
        assert 0.3 < np.mean(a > 0) < 0.7, split  # repeat-or-switch is not known from the region
    assert TaskDistribution.named("hhrc-v1").aversion_magnitude is False  # hhrc-v1's regions bound a, not |a|
    with pytest.raises(ValueError, match="named distribution"):
        TaskDistribution.named("no-such")


def test_hidden_aversion_variants_change_only_what_they_name():
    base = TaskDistribution.named("hidden-aversion")
    strong, drops = TaskDistribution.named("hidden-aversion-strong"), TaskDistribution.named("hidden-aversion-drops")
    assert strong == dataclasses.replace(base, bands=(2.0, 3.5))  # a stronger preference in every region
    assert drops == dataclasses.replace(base, profile_mean=(-1.0, -1.0, -2.8, 0.45, -3.4, 0.15))  # more drops
    # the validation h1s of the variants lose more to the sign a context-free policy does not follow
    gap = lambda d: np.median([abs(p.drop_switch - p.drop_repeat) for p in  # noqa: E731
                               (d.sample_profile(np.random.default_rng(i), "validation") for i in range(200))])
    assert gap(strong) > gap(base) and gap(drops) > gap(base)
    hesitant = TaskDistribution.named("hidden-aversion-drops-hesitant")
    assert hesitant == dataclasses.replace(drops, profile_mean=(-1.0, -1.0, -2.0, 0.45, -3.4, 0.15),
                                           profile_std=(1.5, 1.5, 1.0, 0.3, 0.5, 0.15))
    hes = lambda d: [_logit(d.sample_profile(np.random.default_rng(i), "validation").hesitate)  # noqa: E731
                     for i in range(300)]
    assert np.mean(hes(hesitant)) > np.mean(hes(drops)) + 0.5 and np.std(hes(hesitant)) > 1.5 * np.std(hes(drops))


def test_fickle_variants_draw_the_same_tasks_but_h2s_loyalty_and_pickiness():
    hesitant = TaskDistribution.named("hidden-aversion-drops-hesitant")
    fickle = TaskDistribution.named("hidden-aversion-fickle")
    lenient = TaskDistribution.named("hidden-aversion-fickle-lenient")
    assert fickle == dataclasses.replace(hesitant, loyalty_range=(0.45, 0.6))
    assert lenient == dataclasses.replace(fickle, pickiness_range=(0.35, 0.65))
    for split in ("validation", "test"):
        for a, b, c in zip(*(d.sample_many(np.random.default_rng(3), 30, split) for d in (hesitant, fickle, lenient))):
            assert a.name == b.name == c.name and a.h1 == b.h1 == c.h1 and a.meta == b.meta == c.meta
            assert a.h2.alt_order == b.h2.alt_order == c.h2.alt_order and a.h2.disliked == b.h2.disliked == c.h2.disliked
            assert 0.45 <= b.h2.loyalty <= 0.6 and b.h2.loyalty == c.h2.loyalty
            if b.h2.disliked:
                assert b.h2.pickiness == a.h2.pickiness and 0.35 <= c.h2.pickiness <= 0.65
