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


def gap_closed(returns, context_free, reference) -> np.ndarray:
    """Per task, the share of the gap from the best context-free policy to the reference closed."""
    r, lo, hi = (np.asarray(x, dtype=float) for x in (returns, context_free, reference))
    span = hi - lo
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.abs(span) >= 0.5, (r - lo) / span, np.nan)
