"""Per-task references of the headline on the experiment's fixed validation and test tasks.

    python benchmarks/headline_references.py [--episodes 8] [--sequences 4] [--out benchmarks/results/headline_references.json]

The tasks are those every default run meta-tests on (`sample_tasks` of `ExperimentConfig()`: the first
40 validation and test tasks of the shipped suite, hhrc-v2 by default, the same for every training seed). Per task:
the exact oracle's expected return (`expected_optimal_return`, through the shipped cache
`tasks.oracle_values`; the 1.0 of normalised scores), random (the 0.0), every
context-free heuristic (the best, by mean return over the split, is the headline's 0), and the
Bayes-adaptive reference (`BeliefPolicy` carried across 4 episodes: its returns after 0..3 context
episodes; `--sequences` runs per task), all with the same humans' seed per task.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.tasks import RandomPolicy, TaskDistribution
from hhrc_suite.tasks.bayes import BeliefPolicy, play_with_belief
from hhrc_suite.tasks.episode import play
from hhrc_suite.tasks.oracle_values import exact_oracle_values
from hhrc_suite.tasks.policies import context_free_policies
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.training.experiment import ExperimentConfig, experiment_distribution, sample_tasks


def mc(spec, policy, episodes: int, seed: int) -> float:
    rngs = make_rngs(seed)
    return float(np.mean([play(spec, policy, rngs.humans, rngs.layout) for _ in range(episodes)]))


def bayes_curve(spec, dist, split: str, sequences: int, seed: int) -> list[float]:
    runs = []
    for j in range(sequences):
        policy = BeliefPolicy(dist, split, seed=seed + j)
        policy.set_task(spec)
        rngs = make_rngs(seed + 7919 * (j + 1))
        runs.append([play_with_belief(spec, policy, rngs.humans, rngs.layout) for _ in range(4)])
    return np.mean(runs, axis=0).tolist()


def references(tasks, split: str, episodes: int, sequences: int, dist: TaskDistribution) -> dict:
    cf = context_free_policies()
    out = {"exact_oracle": [], "random": [], "bayes_adaptive": [], **{n: [] for n in cf}}
    for i, spec in enumerate(tasks):
        s = 1000 + i
        out["random"].append(mc(spec, RandomPolicy(), episodes, s))
        for name, policy in cf.items():
            out[name].append(mc(spec, policy, episodes, s))
        out["bayes_adaptive"].append(bayes_curve(spec, dist, split, sequences, s))
    out["exact_oracle"] = exact_oracle_values(tasks)
    best = max(cf, key=lambda n: np.mean(out[n]))
    out["best_context_free_name"] = best
    out["best_context_free"] = out[best]
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--sequences", type=int, default=4)
    parser.add_argument("--out", default="benchmarks/results/headline_references.json")
    parser.add_argument("--suite", default=ExperimentConfig().suite, help="the runs' suite (default: the default's)")
    args = parser.parse_args(argv)
    cfg = ExperimentConfig(suite=args.suite)
    tasks, dist = sample_tasks(cfg), experiment_distribution(cfg)  # the Bayes-adaptive prior: the suite's
    t0 = time.time()
    result = {"suite": cfg.suite, "eval_task_seed": cfg.eval_task_seed, "episodes": args.episodes, "sequences": args.sequences,
              "test": references(tasks["heldout"], "test", args.episodes, args.sequences, dist),
              "validation": references(tasks["validation"], "validation", args.episodes, args.sequences, dist)}
    result["seconds"] = round(time.time() - t0, 1)
    report(result, args.out, leave_out=("test", "validation"))
    return result


if __name__ == "__main__":
    main()
