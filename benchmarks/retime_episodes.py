"""Re-time single episodes of ``bench_physics_real.py`` on one checkout, to compare commits on the same box.

Wall time drifts with the machine and its load (the same episode on the same code took 12.3 s on one day and 19-23 s
on another on this 2-core box), so a speed claim is a ratio: run this on two worktrees alternately, in the same
minutes, and compare. Each spec is TASK_SEED:POLICY:TASK, the bench's own draws (``--tasks`` of them from
``np.random.default_rng(TASK_SEED)`` on the train split) and its ``play`` with ``seed=TASK``.

    python benchmarks/retime_episodes.py --checkout /path/to/worktree 6:oracle:6 6:random:5

``--digest``: after each episode also the bench's ``physics_metrics`` (and refusal metrics) and a SHA-1 of them
with the final qpos (the fourteenth session's check that two checkouts play the same physics), not timed.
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
    ap.add_argument("--digest", action="store_true", help="print a SHA-1 of the physics metrics and final qpos")
    ap.add_argument("specs", nargs="+", help="TASK_SEED:POLICY:TASK")
    args = ap.parse_args(argv)
    root = os.path.abspath(args.checkout)
    if not os.path.isfile(os.path.join(root, "benchmarks", "bench_physics_real.py")):
        ap.error(f"--checkout {root}: no benchmarks/bench_physics_real.py there")
    sys.path[:0] = [os.path.join(root, "benchmarks"), root]  # before any installed hhrc_suite
    import gymnasium as gym
    import numpy as np
    from bench_physics_real import POLICIES, physics_metrics, play, refusal_metrics, watch_refusals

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
        refusals = watch_refusals(env) if args.digest else None
        t0, c0 = time.perf_counter(), time.process_time()
        p = play(env, POLICIES[pol](), seed=k)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        extra = f" {digest(env, p, physics_metrics, refusal_metrics(refusals))}" if args.digest else ""
        env.close()
        print(f"{spec} wall {wall:.1f} s cpu {cpu:.1f} s return {p['return']:.2f} steps {p['steps']} "
              f"load {os.getloadavg()[0]:.1f}{extra} ({root})", flush=True)


def digest(env, p: dict, physics_metrics, refusals: dict) -> str:
    """failures, deepest contact (mm), human-robot contacts, a SHA-1 of the play dict, all physics metrics (which
    stand the finished parts for 1 s) and the final qpos, and the control steps played (with that 1 s)."""
    import hashlib
    import json

    m = {**physics_metrics(env), **refusals}
    qpos = env.unwrapped.sim_env.sim.data.qpos.tobytes()
    sha = hashlib.sha1(json.dumps([p, m], sort_keys=True, default=str).encode() + qpos).hexdigest()[:12]
    return (f"failures {len(m['physical_failures'])} deepest {1000 * m['max_penetration_m']:.2f} mm "
            f"h-r {m['safety_events']} digest {sha} control steps {env.unwrapped.sim_env.timestep}")


if __name__ == "__main__":
    main()
