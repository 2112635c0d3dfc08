"""The rliable aggregate: our numpy IQM is rliable's, intervals hold the point, bad matrices are refused."""

import numpy as np
import pytest

rliable_metrics = pytest.importorskip("rliable.metrics", reason="rliable is not installed (pip install -e '.[test]')")

from hhrc_suite.training.aggregate import aggregate, iqm  # noqa: E402


@pytest.mark.parametrize("shape", [(1, 7), (3, 40), (5, 13), (2, 2)])
def test_numpy_iqm_equals_rliables(shape):
    x = np.random.default_rng(sum(shape)).normal(size=shape) ** 3  # heavy tails: the trimming matters
    assert iqm(x) == pytest.approx(float(rliable_metrics.aggregate_iqm(x)), rel=1e-12, abs=1e-12)


def test_aggregate_intervals_hold_the_point_and_reject_empty():
    m = np.random.default_rng(0).normal(0.5, 0.2, size=(5, 40))
    out = aggregate(m, reps=300)
    for name in ("iqm", "mean"):
        lo, hi = out[f"{name}_ci"]
        assert lo <= out[name] <= hi and hi - lo > 0
    assert out["iqm"] == pytest.approx(float(rliable_metrics.aggregate_iqm(m)))
    assert (out["n_runs"], out["n_tasks"]) == (5, 40)
    with pytest.raises(ValueError, match="no task with a finite score"):
        aggregate(np.full((2, 3), np.nan))


def test_aggregate_intervals_do_not_depend_on_what_drew_before_and_leave_the_global_rng_as_it_was():
    m = np.random.default_rng(1).normal(size=(3, 12))
    np.random.seed(5)
    first = aggregate(m, reps=300)
    np.random.seed(5)
    np.random.random(17)  # another draw from numpy's global generator before the call
    state = np.random.get_state()[1].copy()
    assert aggregate(m, reps=300) == first
    assert (np.random.get_state()[1] == state).all()



def test_gap_closed_leaves_out_tasks_whose_reference_is_below_the_floor():
    from hhrc_suite.training.aggregate import gap_closed

    floor, ref = np.array([-50.0, -50.0, -50.0]), np.array([-40.0, -55.0, -50.2])
    learner = np.array([-45.0, -65.0, -45.0])  # half the gap; below both; above both of a gap of 0.2
    new, old = gap_closed(learner, floor, ref), gap_closed(learner, floor, ref, signed=True)
    assert new[0] == pytest.approx(0.5) and np.isnan(new[1]) and np.isnan(new[2])
    assert old[1] == pytest.approx(3.0)  # the old definition credited a learner below both with 3 gaps


def test_gap_closed_of_means_is_0_at_the_floor_1_at_the_reference_and_counts_every_task():
    from hhrc_suite.training.aggregate import gap_closed, gap_closed_of_means

    rng = np.random.default_rng(2)
    floor = rng.uniform(0.3, 0.6, 40)
    ref = floor + rng.uniform(0.1, 0.3, 40)
    assert gap_closed_of_means(np.tile(floor, (3, 1)), floor, ref)["point"] == pytest.approx(0.0, abs=1e-12)
    assert gap_closed_of_means(np.tile(ref, (3, 1)), floor, ref)["point"] == pytest.approx(1.0)
    # A learner that closes 0.8 of the gap on 30 tasks and loses 0.6 of the range on 10 whose reference is a
    # little below the floor (a context-free rule can beat it on a task): the old per-task shares credit it
    # there, so their IQM is above 0.8; what its mean score closes is below 0.
    ref[30:] = floor[30:] - 0.05
    learner = np.tile(floor + 0.8 * (ref - floor), (3, 1))
    learner[:, 30:] = floor[30:] - 0.6
    signed_iqm = aggregate(gap_closed(learner * 100, floor * 100, ref * 100, signed=True), reps=200)["iqm"]
    of_means = gap_closed_of_means(learner, floor, ref, reps=300)
    expected = (learner.mean() - floor.mean()) / (ref.mean() - floor.mean())
    assert of_means["point"] == pytest.approx(expected)
    assert of_means["point"] < 0 < 0.8 <= signed_iqm
    lo, hi = of_means["ci"]
    assert lo <= of_means["point"] <= hi and hi - lo > 0
    assert gap_closed_of_means(learner, floor, ref, reps=300) == of_means  # the same seed, the same interval
    with pytest.raises(ValueError, match="not above the floor"):
        gap_closed_of_means(learner, ref, floor)
