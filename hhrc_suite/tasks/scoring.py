"""Normalised score: 0 is the random policy, 1 the oracle, per task."""

from __future__ import annotations

import numpy as np

# A task on which the oracle beats random by less than this is left out of
# normalised means (its score would be noise divided by almost nothing).
MIN_RANGE = 0.5


def normalized_scores(returns, random_returns, oracle_returns, min_range: float = MIN_RANGE) -> np.ndarray:
    """Per-task (return - random) / (oracle - random); NaN where the range is below `min_range`."""
    r = np.asarray(returns, dtype=float)
    lo = np.asarray(random_returns, dtype=float)
    hi = np.asarray(oracle_returns, dtype=float)
    span = hi - lo
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(span >= min_range, (r - lo) / span, np.nan)


def mean_normalized_score(returns, random_returns, oracle_returns) -> float:
    scores = normalized_scores(returns, random_returns, oracle_returns)
    return float(np.nanmean(scores)) if np.isfinite(scores).any() else float("nan")


def interquartile_mean(values) -> float:
    """Mean of the middle 50% (NaNs dropped): robust to a few tasks with tiny ranges (Agarwal et al. 2021)."""
    v = np.sort(np.asarray(values, dtype=float)[np.isfinite(values)])
    if len(v) == 0:
        return float("nan")
    lo, hi = int(np.floor(0.25 * len(v))), int(np.ceil(0.75 * len(v)))
    return float(v[lo:hi].mean()) if hi > lo else float(v.mean())


def iqm_normalized_score(returns, random_returns, oracle_returns) -> float:
    """The headline aggregate: interquartile mean of per-task normalised scores."""
    return interquartile_mean(normalized_scores(returns, random_returns, oracle_returns))
