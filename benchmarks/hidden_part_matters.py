"""Does the hidden part of a task matter? A number for the default distribution.

    python benchmarks/hidden_part_matters.py [--tasks 300] [--episodes 10] [--split train]

For each task: the mean return of the random policy (R), of each heuristic that
ignores the hidden part, of the greedy oracle, and the exact oracle's expected return (O,
`planner.expected_optimal_return`, told h1's profile, h2's traits and each episode's order).
The issue-12 measurements on the test region are in `humans_matter.py`.
A policy's normalised score on a task is (return - R) / (O - R) (tasks where
O - R < 0.5 are left out of the mean and counted). The number that
matters is what the *best* heuristic loses: 1 - its mean normalised score.
Goal (issue #2): at least 0.15.
"""

from __future__ import annotations

import argparse

import numpy as np

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.tasks import TaskDistribution, baseline_policies, theoretical_max
from hhrc_suite.tasks.episode import mean_return
from hhrc_suite.tasks.planner import expected_optimal_return
from hhrc_suite.tasks.scoring import MIN_RANGE, iqm_normalized_score, mean_normalized_score


def measure(n_tasks: int, episodes: int, split: str, seed: int = 0) -> dict:
    dist = TaskDistribution.default()
    tasks = dist.sample_many(np.random.default_rng(seed), n_tasks, split)
    policies = baseline_policies()
    returns = {name: np.zeros(n_tasks) for name in policies}
    for i, spec in enumerate(tasks):
        for name, policy in policies.items():
            # the same humans' seed for every policy on a task: common random numbers
            returns[name][i] = mean_return(spec, policy, episodes, seed=1000 + i)
    returns["greedy-oracle"] = returns.pop("oracle")
    returns["oracle"] = np.array([expected_optimal_return(spec) for spec in tasks])
    rand, oracle = returns["random"], returns["oracle"]
    scores = {name: mean_normalized_score(r, rand, oracle) for name, r in returns.items()}
    iqm = {name: iqm_normalized_score(r, rand, oracle) for name, r in returns.items()}
    heuristics = {k: v for k, v in scores.items() if k.startswith("heuristic")}
    best = max(heuristics, key=heuristics.get)
    return {
        "split": split,
        "tasks": n_tasks,
        "episodes_per_task": episodes,
        "mean_return": {name: round(float(r.mean()), 3) for name, r in returns.items()},
        "theoretical_max": round(float(np.mean([theoretical_max(t) for t in tasks])), 3),
        "normalized_score": {k: round(v, 3) for k, v in scores.items()},
        "tasks_left_out": int(np.sum(oracle - rand < MIN_RANGE)),
        "best_heuristic": best,
        "best_heuristic_loss": round(1.0 - heuristics[best], 3),
        # the interquartile mean, the aggregate training reports (robust to tiny-range tasks)
        "normalized_score_iqm": {k: round(v, 3) for k, v in iqm.items()},
        "best_heuristic_loss_iqm": round(1.0 - max(v for k, v in iqm.items() if k.startswith("heuristic")), 3),
    }


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=int, default=300)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--split", default="train", choices=["train", "validation", "test", "heldout"])
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    result = measure(args.tasks, args.episodes, args.split)
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
