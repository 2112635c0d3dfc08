"""Aggregate per-task normalised scores as rliable does (Agarwal et al. 2021).

A score matrix is (runs x tasks). IQM and mean come with 95% stratified bootstrap intervals
(rliable resamples runs within each task; with one run it resamples tasks too, else the interval
would be a point). "bottom_quartile" is the mean of the lowest quarter of the per-task scores
averaged over runs: how the worst tasks fare. Tasks with a NaN score (a random-to-oracle range too
small to normalise by) are left out.
"""

from __future__ import annotations

import contextlib

import numpy as np

REPS = 2000  # bootstrap resamples (rliable's default 50,000 takes seconds per call for no visible change)


@contextlib.contextmanager
def rliable_rng(seed: int):
    """Seed numpy's global generator for the duration, then restore it: rliable 1.2's StratifiedBootstrap
    draws its indices from it (not from the random_state it is given), so the same scores and seed give the
    same intervals whatever ran before in the process."""
    saved = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(saved)


def bottom_quartile(matrix: np.ndarray) -> float:
    per_task = np.sort(np.asarray(matrix, dtype=float).mean(axis=0))
    k = max(1, int(np.ceil(0.25 * len(per_task))))
    return float(per_task[:k].mean())


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean of all scores (rliable's ``aggregate_iqm``, scipy's 25% ``trim_mean``), in numpy:
    the bootstrap calls it thousands of times and scipy's wrapper costs 0.4 ms a call."""
    a = np.sort(np.asarray(scores, dtype=float), axis=None)
    cut = int(0.25 * a.size)
    return float(a[cut:a.size - cut].mean())


def aggregate(matrix, reps: int = REPS, seed: int = 0) -> dict:
    """{"iqm", "iqm_ci", "mean", "mean_ci", "bottom_quartile", "n_runs", "n_tasks"} of a (runs x tasks) matrix."""
    from rliable import library as rly
    from rliable import metrics

    m = np.atleast_2d(np.asarray(matrix, dtype=float))
    m = m[:, np.isfinite(m).all(axis=0)]
    if m.size == 0:
        raise ValueError("aggregate: no task with a finite score in every run")
    funcs = {"iqm": iqm, "mean": metrics.aggregate_mean}
    out = {"n_runs": int(m.shape[0]), "n_tasks": int(m.shape[1])}
    for name, fn in funcs.items():
        with rliable_rng(seed):
            point, ci = rly.get_interval_estimates({"x": m}, lambda x, fn=fn: np.array([fn(x)]), reps=reps,
                                                   task_bootstrap=m.shape[0] == 1,
                                                   random_state=np.random.RandomState(seed))
        out[name] = float(point["x"][0])
        out[f"{name}_ci"] = [float(ci["x"][0, 0]), float(ci["x"][1, 0])]
    out["bottom_quartile"] = bottom_quartile(m)
    return out


MIN_GAP = 0.5  # in return: a task whose reference is not this far above the floor has no gap to close


def gap_closed(returns, context_free, reference, signed: bool = False) -> np.ndarray:
    """Per task, the share of the gap from the best context-free policy to the reference closed; NaN (left
    out of `aggregate`) where the reference is less than MIN_GAP above the floor: where it is below, the
    share's sign flips and a learner below both would be credited with more than the whole gap.
    ``signed=True``: the definition before 2026-12-25 (any |gap| >= MIN_GAP kept, negative gaps included)."""
    r, lo, hi = (np.asarray(x, dtype=float) for x in (returns, context_free, reference))
    span = hi - lo
    kept = np.abs(span) >= MIN_GAP if signed else span >= MIN_GAP
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(kept, (r - lo) / span, np.nan)


def gap_closed_of_means(scores, context_free, reference, reps: int = REPS, seed: int = 0) -> dict:
    """{"point", "ci", "n_tasks"}: the share of the gap from the context-free policy to the reference that the
    MEAN score closes, (mean score - mean floor) / (mean reference - mean floor), over a (runs x tasks) matrix
    and per-task floors and references, all normalised per task (random 0, oracle 1) so that tasks weigh the
    same. Unlike the IQM of per-task shares (`gap_closed`), it needs no task's gap to be positive (a
    context-free rule can beat the reference on a task) and no task with a gap near 0 can carry it; it
    counts every task, trimming none. 95% percentile bootstrap over tasks, each task's learner,
    floor and reference resampled together (scipy.stats.bootstrap, paired)."""
    from scipy import stats

    m = np.atleast_2d(np.asarray(scores, dtype=float))
    lo, hi = np.asarray(context_free, dtype=float), np.asarray(reference, dtype=float)
    keep = np.isfinite(m).all(axis=0) & np.isfinite(lo) & np.isfinite(hi)
    if not keep.any():
        raise ValueError("gap_closed_of_means: no task with a finite score, floor and reference")
    closed, gap = m[:, keep].mean(axis=0) - lo[keep], hi[keep] - lo[keep]
    if gap.mean() <= 0:
        raise ValueError(f"gap_closed_of_means: the reference is not above the floor on average ({gap.mean():.4g})")

    def share(c, g, axis=-1):
        return c.mean(axis=axis) / g.mean(axis=axis)

    res = stats.bootstrap((closed, gap), share, paired=True, vectorized=True, n_resamples=reps,
                          method="percentile", rng=np.random.default_rng(seed))
    ci = res.confidence_interval
    return {"point": float(share(closed, gap)), "ci": [float(ci.low), float(ci.high)], "n_tasks": int(keep.sum())}
