"""The final meta-test of a run: summary.json's numbers and the per-task returns behind them.

``heldout_*`` keys are the test region (their names predate the validation region); ``validation_*``
the validation region, on which hyperparameters are chosen. ``*cumulative*``: the sum of the returns
of the four meta-test episodes (after 0, 1, 2, 3 context episodes), what a user of the policy gets
while it adapts. ``intervals``: IQM, mean (with 95% stratified bootstrap intervals) and bottom
quartile of the per-task scores normalised from random (0) to the exact oracle (1), this run alone.
``oracle_return`` is the exact oracle's expected return (the greedy planner's is ``greedy_oracle_return``;
runs whose baselines.json predates the exact oracle keep the greedy one in both).
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.tasks.scoring import iqm_normalized_score, normalized_scores
from hhrc_suite.training.experiment import best_heuristic
from hhrc_suite.training.scores import CURVE_EPISODES, meta_test_scores, oracle_reference

__all__ = ["final_summary", "write_meta_test"]


def _intervals(returns: np.ndarray, base: dict) -> dict:
    try:
        from hhrc_suite.training.aggregate import aggregate
    except ImportError:  # rliable is an optional dependency (the test and ray extras)
        return {"error": "rliable not installed: pip install rliable"}
    out = {}
    top = oracle_reference(base)
    for name, values, lo, hi in (("final", returns[:, -1], base["random"], top),
                                 ("cumulative", returns.sum(axis=1), 4 * np.asarray(base["random"]),
                                  4 * np.asarray(top))):
        scores = normalized_scores(values, lo, hi)
        try:
            out[name] = aggregate(scores[None, :])
        except ValueError as e:
            out[name] = {"error": str(e)}
    return out


def _split(trainer, tasks, base, rollouts) -> dict:
    s = meta_test_scores(trainer, tasks, base, rollouts)
    s["cumulative"] = float(s["returns"].sum(axis=1).mean())
    return s


def final_summary(cfg, pearl, sac, tasks, baselines, eval_train, state_flags: dict) -> tuple[dict, dict]:
    """(summary.json's contents, the per-task returns written to meta_test.json)."""
    held = _split(pearl, tasks["heldout"], baselines["heldout"], cfg.eval_rollouts)
    train = _split(pearl, eval_train, baselines["train"], cfg.eval_rollouts)
    sac_held = _split(sac, tasks["heldout"], baselines["heldout"], cfg.eval_rollouts)
    sac_train = _split(sac, eval_train, baselines["train"], cfg.eval_rollouts)
    b_held = baselines["heldout"]
    heuristic = best_heuristic(b_held)
    top = oracle_reference(b_held)
    oracle, rand, sac_ret = float(np.mean(top)), float(np.mean(b_held["random"])), sac_held["final_return"]
    gap = oracle - sac_ret
    summary = {
        # the contract (issue #4); heldout = the test region
        "heldout_return": held["final_return"],
        "train_return": train["final_return"],
        "theoretical_max": float(np.mean(b_held["theoretical_max"])),
        "oracle_return": oracle,
        "non_adaptive_return": sac_ret,
        "random_return": rand,
        "heldout_normalized_score": held["score"],
        # more
        "train_normalized_score": train["score"],
        "heldout_normalized_score_mean": held["score_mean"],
        "train_normalized_score_mean": train["score_mean"],
        "non_adaptive_normalized_score": sac_held["score"],
        "non_adaptive_train_return": sac_train["final_return"],
        "heuristic_return": float(np.mean(b_held[heuristic])),
        "heuristic_name": heuristic,
        "heuristic_normalized_score": iqm_normalized_score(b_held[heuristic], b_held["random"], top),
        "greedy_oracle_return": float(np.mean(b_held["oracle"])),
        "gap_closed": (held["final_return"] - sac_ret) / gap if abs(gap) > 1e-9 else float("nan"),
        "train_minus_heldout_score": train["score"] - held["score"],
        "heldout_cumulative_return": held["cumulative"],
        "non_adaptive_cumulative_return": sac_held["cumulative"],
        "adaptation": {
            "heldout_return": held["curve"], "train_return": train["curve"],
            "heldout_score": held["score_curve"], "train_score": train["score_curve"],
            "non_adaptive_heldout_return": sac_held["curve"],
        },
        "intervals": {"heldout": _intervals(held["returns"], b_held),
                      "non_adaptive_heldout": _intervals(sac_held["returns"], b_held)},
        "n_train_tasks": len(tasks["train"]), "n_heldout_tasks": len(tasks["heldout"]),
        "pearl_iterations": pearl.iteration, "pearl_env_steps": pearl.env_steps,
        "sac_iterations": sac.iteration, "seed": cfg.seed, "variant": cfg.pearl.variant,
        "stopped_by_budget": bool(state_flags.get("pearl_stopped_by_budget") or state_flags.get("sac_stopped_by_budget")),
        "score_aggregate": "interquartile mean of per-task scores (rliable); *_mean keys hold plain means",
    }
    per_task = {"heldout": {"pearl": held["returns"].tolist(), "sac": sac_held["returns"].tolist()}}
    if baselines.get("validation") and tasks.get("validation"):
        b_val = baselines["validation"]
        val = _split(pearl, tasks["validation"], b_val, cfg.eval_rollouts)
        sac_val = _split(sac, tasks["validation"], b_val, cfg.eval_rollouts)
        summary.update({
            "validation_return": val["final_return"], "validation_normalized_score": val["score"],
            "validation_cumulative_return": val["cumulative"], "non_adaptive_validation_return": sac_val["final_return"],
            "non_adaptive_validation_cumulative_return": sac_val["cumulative"],
            "validation_minus_heldout_score": val["score"] - held["score"],
            "n_validation_tasks": len(tasks["validation"]),
        })
        summary["adaptation"]["validation_return"] = val["curve"]
        summary["intervals"]["validation"] = _intervals(val["returns"], b_val)
        per_task["validation"] = {"pearl": val["returns"].tolist(), "sac": sac_val["returns"].tolist()}
    return summary, per_task


def write_meta_test(folder, per_task: dict) -> None:
    """RUN/meta_test.json: per split and learner, (tasks x 4) returns after 0..3 context episodes."""
    folder.write_json("meta_test.json", {"context_episodes": list(CURVE_EPISODES), **per_task})
