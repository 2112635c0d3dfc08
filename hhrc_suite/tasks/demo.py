"""`hhrc-demo`: play symbolic episodes of a task with the baseline policies.

    hhrc-demo [--task two-towers|PATH] [--episodes 20] [--seed 0]

Prints each baseline's mean return beside the task's theoretical maximum.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from hhrc_suite.tasks import TaskDistribution, TaskSpec, baseline_policies, theoretical_max
from hhrc_suite.tasks.episode import mean_return

LIBRARY = Path(__file__).resolve().parent / "library"


def load_task(task: str) -> TaskSpec:
    """A TaskSpec from a JSON path or a built-in task name (the core only: no environment import)."""
    path = Path(task)
    if not path.exists() and (LIBRARY / f"{task}.json").exists():
        path = LIBRARY / f"{task}.json"
    return TaskSpec.from_file(path)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="hhrc-demo", description=__doc__.split("\n")[0])
    parser.add_argument("--task", default="two-towers", help="a built-in task name or a TaskSpec JSON file")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        spec = load_task(args.task)
    except ValueError as err:
        parser.error(str(err))
    if spec.h1 is None:
        spec = spec.with_h1(TaskDistribution.default().sample_profile(np.random.default_rng(args.seed)))
    print(f"task {spec.name}: {len(spec.subgoals)} sub-goals, {spec.min_steps} blocks, horizon {spec.horizon}")
    print(f"h1 (hidden from the policies but the oracle): drop_repeat={spec.h1.drop_repeat:.2f} "
          f"drop_switch={spec.h1.drop_switch:.2f}")
    print(f"{'theoretical max':>18s}: {theoretical_max(spec):8.2f}")
    for name, policy in baseline_policies().items():
        mean = mean_return(spec, policy, args.episodes, args.seed)
        print(f"{name:>18s}: {mean:8.2f}  (mean of {args.episodes} episodes)")


if __name__ == "__main__":
    main()
