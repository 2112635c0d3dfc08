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
