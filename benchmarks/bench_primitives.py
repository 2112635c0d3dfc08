"""Pick-and-hand-over success over random layouts, failures by cause, steps per primitive, and
HHRCHandover's env.step cost as a ratio to robosuite's Lift measured in the same process
(one arm, ``--robot``; every arm at once: benchmarks/bench_arms.py).

    .venv/bin/python benchmarks/bench_primitives.py --n 200 --out benchmarks/results/primitives_panda.json
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import time
from collections import Counter

import numpy as np
from common import step_cost  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
import robosuite

import hhrc_suite  # noqa: F401  (registers HHRCHandover)
from hhrc_suite.controllers import apply_model_fixes, hand_over, pick

logging.getLogger("robosuite_logs").setLevel(logging.ERROR)



def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=200, help="random layouts (episodes)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--robot", default="Panda")
    ap.add_argument("--timestep", type=float, default=None, help="simulation timestep of HHRCHandover (None: 0.002)")
    ap.add_argument("--cost-steps", type=int, default=300, help="env.step calls per env for the cost ratio")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    args = ap.parse_args(argv)

    env = robosuite.make("HHRCHandover", robots=args.robot, seed=args.seed, simulation_timestep=args.timestep)
    apply_model_fixes(env)  # no-op for the Panda (and where the env applied it already)
    causes: Counter = Counter()
    steps = {"pick": [], "hand_over": [], "total": []}
    wall = []
    layouts = []  # per-layout outcome, for diagnosing failures
    for i in range(args.n):
        env.reset()
        t = time.perf_counter()
        r1_block = env.scene.block_pos(0).copy()
        r1 = pick(env, env.scene.block_pos(0), obj=env.block)
        steps["pick"].append(r1.steps)
        total = r1.steps
        if r1.success:
            r2 = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
            steps["hand_over"].append(r2.steps)
            total += r2.steps
            outcome = "ok" if (r2.success and env._check_success()) else (r2.reason if not r2.success else "not_received")
            if outcome != "ok":
                outcome = f"hand_over:{outcome}"
        else:
            outcome = f"pick:{r1.reason}"
        causes[outcome] += 1
        layouts.append({"i": i, "outcome": outcome, "pick_steps": r1.steps, "total_steps": total,
                        "block_pos": [round(float(x), 4) for x in r1_block],
                        "phase_steps": {**r1.info.get("phase_steps", {}), **(r2.info.get("phase_steps", {}) if r1.success else {})}})
        steps["total"].append(total)
        wall.append(time.perf_counter() - t)

    # env.step cost, same process, same robot: HHRCHandover vs robosuite's Lift
    lift = robosuite.make(
        "Lift", robots=args.robot, has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, seed=args.seed
    )
    c_lift = step_cost(lift, args.cost_steps)
    c_hhrc = step_cost(env, args.cost_steps)
    c_lift2 = step_cost(lift, args.cost_steps)  # repeated to average out drift
    c_lift = 0.5 * (c_lift + c_lift2)

    n_ok = causes.get("ok", 0)
    res = {
        "n": args.n,
        "robot": args.robot,
        "simulation_timestep": env.sim.model.opt.timestep,
        "control_freq": env.control_freq,
        "success": n_ok,
        "success_rate": n_ok / max(1, args.n),
        "failures": {k: v for k, v in causes.items() if k != "ok"},
        "steps": {k: {"mean": float(np.mean(v)) if v else None, "max": int(np.max(v)) if v else None} for k, v in steps.items()},
        "wall_s_per_episode": {"mean": float(np.mean(wall)), "max": float(np.max(wall))},
        "step_cost_s": {"HHRCHandover": c_hhrc, "Lift": c_lift},
        "step_cost_ratio_vs_lift": c_hhrc / c_lift,
        "failed_layouts": [x for x in layouts if x["outcome"] != "ok"],
    }
    print(f"pick + hand over, {args.robot}, {args.n} random layouts, dt={res['simulation_timestep']}")
    print(f"  success            {n_ok}/{args.n}")
    for k, v in sorted(res["failures"].items()):
        print(f"  failure {k:<22s} {v}")
    print(f"  {'primitive':<12s} {'mean steps':>10s} {'max':>5s}")
    for k, v in res["steps"].items():
        if v["mean"] is not None:
            print(f"  {k:<12s} {v['mean']:10.1f} {v['max']:5d}")
    print(f"  wall per episode   {res['wall_s_per_episode']['mean']:.2f} s (max {res['wall_s_per_episode']['max']:.2f})")
    print(f"  env.step cost      HHRCHandover {c_hhrc * 1e3:.2f} ms, Lift {c_lift * 1e3:.2f} ms, ratio {res['step_cost_ratio_vs_lift']:.2f}")
    if args.out:
        os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
        with open(args.out, "w") as f:
            json.dump(res, f, indent=2)
    return res


if __name__ == "__main__":
    main()
