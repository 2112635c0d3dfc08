"""Re-time single episodes of ``bench_physics_real.py`` on one checkout, to compare commits on the same box.

Wall time drifts with the machine and its load (the same episode on the same code took 12.3 s on one day and 19-23 s
on another on this 2-core box), so a speed claim is a ratio: run this on two worktrees alternately, in the same
minutes, and compare. Each spec is TASK_SEED:POLICY:TASK, the bench's own draws (``--tasks`` of them from
``np.random.default_rng(TASK_SEED)`` on the train split) and its ``play`` with ``seed=TASK``.

    python benchmarks/retime_episodes.py --checkout /path/to/worktree 6:oracle:6 6:random:5
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkout", default=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                    help="the repository checkout whose code plays (default: this one)")
    ap.add_argument("specs", nargs="+", help="TASK_SEED:POLICY:TASK")
    args = ap.parse_args(argv)
    root = os.path.abspath(args.checkout)
    if not os.path.isfile(os.path.join(root, "benchmarks", "bench_physics_real.py")):
        ap.error(f"--checkout {root}: no benchmarks/bench_physics_real.py there")
    sys.path[:0] = [os.path.join(root, "benchmarks"), root]  # before any installed hhrc_suite
    import gymnasium as gym
    import numpy as np
    from bench_physics_real import POLICIES, play

    import hhrc_suite
    from hhrc_suite.tasks.distribution import TaskDistribution

    if not os.path.abspath(hhrc_suite.__file__).startswith(root):
        sys.exit(f"imported {hhrc_suite.__file__}, not the checkout's code under {root}")
    for spec in args.specs:
        try:
            seed, pol, k = spec.split(":")
            seed, k = int(seed), int(k)
        except ValueError:
            ap.error(f"{spec!r}: want TASK_SEED:POLICY:TASK, e.g. 6:oracle:6")
        if pol not in POLICIES:
            ap.error(f"{spec!r}: policy {pol!r} is not one of {sorted(POLICIES)}")
        dist, rng = TaskDistribution.default(), np.random.default_rng(seed)
        task = [dist.sample(rng, "train") for _ in range(k + 1)][k]
        env = gym.make("hhrc/Build-v0", task=task)
        t0, c0 = time.perf_counter(), time.process_time()
        p = play(env, POLICIES[pol](), seed=k)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        env.close()
        print(f"{spec} wall {wall:.1f} s cpu {cpu:.1f} s return {p['return']:.2f} steps {p['steps']} "
              f"load {os.getloadavg()[0]:.1f} ({root})", flush=True)


if __name__ == "__main__":
    main()
