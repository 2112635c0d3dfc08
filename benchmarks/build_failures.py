"""Physical failures of `hhrc/Build-v0` under a greedy, "sticky" policy.

    python benchmarks/build_failures.py [--tasks 6] [--max-steps 30] [--seed-offset 0]
                                        [--out benchmarks/results/build_failures.json]

A learned greedy policy asks for the same color again after a failed step; if
the body then picks the same badly placed block, one failure becomes many.
This policy does exactly that: the best heuristic (`HeuristicPolicy("repeat")`),
except that after a physical failure it repeats the failed color. It runs on
the first N held-out tasks of `TaskDistribution.default()` (rng seed 0) and
counts failures per high-level step, by reason, and how many hit a block that
had already failed from where it lay.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np

import hhrc_suite  # noqa: F401  (registers hhrc/Build-v0)
from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.tasks import TaskDistribution
from hhrc_suite.tasks.policies import HeuristicPolicy


def run_task(spec, seed: int, max_steps: int) -> list[dict]:
    env = gym.make("hhrc/Build-v0", task=spec)
    obs, info = env.reset(seed=seed)
    policy, rng = HeuristicPolicy("repeat"), np.random.default_rng(seed)
    failed_at: dict[int, np.ndarray] = {}  # block -> xy where its last failure left it
    rows, retry = [], None
    for t in range(max_steps):
        mask = info["action_mask"]
        action = retry if retry is not None and mask[retry] else policy.act(obs, mask, rng)
        obs, _, terminated, truncated, info = env.step(action)
        failure = info["physical_failure"]
        block = info["physics"]["primitives"].get("block")
        row = {"t": t, "color": int(action), "failure": failure, "outcome": info["outcome"]}
        if block:
            i, xy = block["index"], np.asarray(block["pos"][:2])
            row.update(block=i, same_block_as_a_failure=i in failed_at and bool(np.linalg.norm(xy - failed_at[i]) < 0.015))
            if failure is not None:
                failed_at[i] = xy
            elif info["outcome"] != "none":
                failed_at.pop(i, None)
        rows.append(row)
        retry = int(action) if failure is not None else None
        if terminated or truncated:
            break
    env.close()
    return rows


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=int, default=6)
    parser.add_argument("--max-steps", type=int, default=30, help="high-level steps per task at most")
    parser.add_argument("--seed-offset", type=int, default=0, help="task i is reset with seed i + offset")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/build_failures.json"))
    args = parser.parse_args(argv)
    tasks = TaskDistribution.default().sample_many(np.random.default_rng(0), args.tasks, "heldout")
    start, rows = time.perf_counter(), []
    for i, spec in enumerate(tasks):
        rows += [{"task": spec.name, **r} for r in run_task(spec, i + args.seed_offset, args.max_steps)]
    failures = [r for r in rows if r["failure"]]
    result = {
        "steps": len(rows),
        "failures": len(failures),
        "failures_per_step": len(failures) / max(len(rows), 1),
        "by_reason": dict(Counter(r["failure"] for r in failures)),
        "failures_on_a_block_that_had_failed_there": sum(1 for r in failures if r.get("same_block_as_a_failure")),
        "placed_or_handed_over": sum(1 for r in rows if r["outcome"] in ("placed", "refused", "dropped")),
        "wall_s": time.perf_counter() - start,
        "args": vars(args) | {"out": str(args.out)},
        "rows": rows,
    }
    report(result, args.out, leave_out=("rows",))
    return result


if __name__ == "__main__":
    main()
