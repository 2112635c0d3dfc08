"""The aggregate of a sweep over seeds: means, rliable IQM with stratified bootstrap CIs, Fig. 3 with a band.

Per config, the held-out normalised scores of every (seed, task) pair form rliable's
(runs x tasks) matrix; tasks whose oracle beats random by too little to normalise
(NaN, `tasks.scoring.MIN_RANGE`) are left out of each aggregate. Without rliable
the point estimates are given and the intervals are left out (and say so).
"""

from __future__ import annotations

import csv
import json
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hhrc_suite.tasks.scoring import normalized_scores  # noqa: E402
from hhrc_suite.training.aggregate import rliable_rng  # noqa: E402
from hhrc_suite.training.scores import oracle_reference  # noqa: E402

KEYS = ("heldout_normalized_score", "train_normalized_score", "gap_closed", "heldout_return", "train_return",
        "oracle_return", "non_adaptive_return", "random_return", "theoretical_max", "heuristic_return",
        "wall_time_s")
EVAL_FILE = "sweep_eval.json"  # the run's held-out meta-test as `hhrc-eval RUN` gives it: per-task returns


def read_json(path: Path):
    return json.loads(Path(path).read_text())


def task_scores(run_dir: str) -> np.ndarray:
    """Held-out normalised score per task of one finished run (from its per-task meta-test)."""
    run = Path(run_dir)
    returns = read_json(run / EVAL_FILE)["per_task_final_return"]
    base = read_json(run / "baselines.json")["heldout"]
    n = len(returns)
    return normalized_scores(returns, base["random"][:n], oracle_reference(base)[:n])


def _finite_iqm_mean(x: np.ndarray) -> np.ndarray:
    v = x[np.isfinite(x)]
    if v.size == 0:
        return np.array([np.nan, np.nan])
    from rliable import metrics

    return np.array([metrics.aggregate_iqm(v), np.mean(v)])  # (rliable's aggregate_mean wants a matrix)


def interval_estimates(matrix: np.ndarray, reps: int, seed: int = 0) -> dict:
    """IQM and mean of a (runs x tasks) score matrix with 95% stratified bootstrap CIs (rliable)."""
    try:
        from rliable import library
    except ImportError:
        finite = matrix[np.isfinite(matrix)]
        lo, hi = int(np.floor(0.25 * finite.size)), int(np.ceil(0.75 * finite.size))
        iqm = float(np.sort(finite)[lo:hi].mean()) if finite.size else float("nan")
        note = "rliable is not installed (pip install 'hhrc-suite[ray]'): no intervals"
        return {"iqm": {"value": iqm, "ci95": None}, "mean": {"value": float(np.mean(finite)), "ci95": None},
                "note": note}
    with rliable_rng(seed), warnings.catch_warnings():  # arch warns that rliable still passes a RandomState
        warnings.simplefilter("ignore", FutureWarning)
        points, intervals = library.get_interval_estimates({"x": matrix}, _finite_iqm_mean, reps=reps,
                                                           random_state=np.random.RandomState(seed))
    out = {}
    for i, name in enumerate(("iqm", "mean")):
        ci = [float(intervals["x"][0][i]), float(intervals["x"][1][i])]
        out[name] = {"value": float(points["x"][i]), "ci95": ci if all(np.isfinite(ci)) else None}
    out["note"] = f"rliable stratified bootstrap, {reps} samples, 95% percentile intervals"
    return out


def aggregate(trials, reps: int = 2000) -> dict:
    """Per config: n_seeds, mean/std/values of the summary keys, and held-out score IQM and mean with CIs."""
    by_config: dict[str, list] = {}
    for t in trials:
        by_config.setdefault(t.config, []).append(t)
    configs = {}
    for name, group in by_config.items():
        summaries = [read_json(Path(t.run_dir) / "summary.json") for t in group]
        agg: dict = {"n_seeds": len(group), "seeds": [t.seed for t in group], "overrides": group[0].sets}
        for key in KEYS:
            values = np.array([s.get(key, np.nan) for s in summaries], dtype=float)
            agg[key] = {"mean": float(np.mean(values)),
                        "std": float(np.std(values, ddof=1)) if len(values) > 1 else 0.0,
                        "values": values.tolist()}
        rows = [task_scores(t.run_dir) for t in group]
        width = max(len(r) for r in rows)
        matrix = np.full((len(rows), width), np.nan)
        for i, r in enumerate(rows):
            matrix[i, : len(r)] = r
        est = interval_estimates(matrix, reps)
        agg["heldout_score_iqm"], agg["heldout_score_mean"] = est["iqm"], est["mean"]
        agg["intervals"] = est["note"]
        configs[name] = agg
    return {"configs": configs,
            "scores": "held-out normalised score per (seed, task) from each run's sweep_eval.json "
                      "(hhrc-eval RUN); 0 = random, 1 = oracle"}


def learning_curves(run_dirs: list[str], split: str) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, returns (seeds x evaluations)) of PEARL's evaluations at the iterations all seeds reached."""
    per_run = []
    for run in run_dirs:
        with open(Path(run) / "metrics.csv", newline="") as f:
            rows = {int(r["iteration"]): r for r in csv.DictReader(f) if r["phase"] == "pearl"}
        per_run.append(rows)
    common = sorted(set.intersection(*(set(r) for r in per_run))) if per_run else []
    steps = np.array([[float(r[i]["env_steps"]) for i in common] for r in per_run])
    returns = np.array([[float(r[i][f"{split}_return"]) for i in common] for r in per_run])
    return steps.mean(axis=0) if len(common) else np.array([]), returns


def plot_sweep(trials, agg: dict, root: Path) -> list[str]:
    """fig3.png (returns over training, mean and min-max band over seeds, per config) and aggregate.png."""
    by_config: dict[str, list] = {}
    for t in trials:
        by_config.setdefault(t.config, []).append(t)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), sharey=True)
    for ax, split, title in ((axes[0], "train", "training tasks"), (axes[1], "heldout", "held-out tasks")):
        for i, (name, group) in enumerate(by_config.items()):
            steps, returns = learning_curves([t.run_dir for t in group], split)
            if returns.size == 0:
                continue
            color = f"C{i % 10}"
            ax.plot(steps, returns.mean(axis=0), "o-", color=color, label=f"PEARL {name} ({len(group)} seeds)")
            ax.fill_between(steps, returns.min(axis=0), returns.max(axis=0), color=color, alpha=0.2)
        first = agg["configs"][next(iter(by_config))]
        lines = (("theoretical_max", "theoretical maximum", "k", "--"), ("oracle_return", "oracle", "g", "-."),
                 ("heuristic_return", "best heuristic", "m", ":"), ("non_adaptive_return", "non-adaptive SAC", "r", ":"))
        if split == "heldout":
            for key, label, color, style in lines:
                ax.axhline(first[key]["mean"], color=color, linestyle=style, label=f"{label} (mean over seeds)")
        ax.set_title(f"meta-test on {title}")
        ax.set_xlabel("environment steps (meta-training)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("return after 3 context episodes")
    fig.suptitle("PEARL: mean over seeds, band from the lowest to the highest seed", fontsize=10)
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.14, 1, 1))
    fig3 = Path(root) / "fig3.png"
    fig.savefig(fig3, dpi=120)
    plt.close(fig)
    return [str(fig3), plot_intervals(agg, Path(root) / "aggregate.png")]


def plot_intervals(agg: dict, path: Path) -> str:
    """IQM and mean held-out score per config with their 95% CIs (rliable's figure, in plain matplotlib)."""
    names = list(agg["configs"])
    fig, axes = plt.subplots(1, 2, figsize=(9, 1.2 + 0.5 * len(names)), sharey=True)
    for ax, key, title in ((axes[0], "heldout_score_iqm", "IQM"), (axes[1], "heldout_score_mean", "mean")):
        for y, name in enumerate(names):
            est = agg["configs"][name][key]
            ci = est["ci95"] or [est["value"], est["value"]]
            ax.plot(ci, [y, y], color=f"C{y % 10}", linewidth=6, alpha=0.5, solid_capstyle="butt")
            ax.plot([est["value"]], [y], "k|", markersize=14)
        ax.set_title(f"held-out normalised score, {title}")
        ax.set_yticks(range(len(names)), names)
        ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return str(path)
