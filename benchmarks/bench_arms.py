"""The primitives on every single-arm robot robosuite 1.5.2 ships, in robosuite's Lift and Stack and
in HHRCHandover: success over random layouts, failures by cause, mean/max control steps per primitive.

    nice -n 10 .venv/bin/python benchmarks/bench_arms.py --lift 200 --handover 200 --stack 100 \\
        --out benchmarks/results/arms.json

Each env gets ``apply_model_fixes`` first (a no-op where the env already applied it). Episodes:
Lift: ``pick`` the cube (success: robosuite's ``_check_success``); HHRCHandover: ``pick`` then
``hand_over`` to h1's palm (success: the env's ``_check_success``); Stack: ``pick`` cube A,
``place`` it on cube B, ``retreat`` (success: robosuite's ``_check_success``). The result file is
rewritten after every (arm, task), so a run cut short keeps what it finished.
"""

from __future__ import annotations

import argparse
import logging
import time
from collections import Counter, defaultdict

import numpy as np
from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
import robosuite

import hhrc_suite  # noqa: F401  (registers HHRCHandover)
from hhrc_suite.controllers import apply_model_fixes, hand_over, pick, place, retreat

logging.getLogger("robosuite_logs").setLevel(logging.ERROR)
ARMS = ("Panda", "Sawyer", "IIWA", "Jaco", "Kinova3", "UR5e")
STACK_GAP = 0.045  # cube A's center above cube B's: their half sizes (0.02 + 0.025)


def _make(task: str, robot: str, seed: int):
    kw = {} if task == "HHRCHandover" else dict(has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False)
    env = robosuite.make(task, robots=robot, seed=seed, **kw)
    apply_model_fixes(env)
    return env


def _lift(env):
    r = pick(env, env.sim.data.body_xpos[env.cube_body_id], obj=env.cube)
    return [("pick", r)], r.success and env._check_success()


def _handover(env):
    r1 = pick(env, env.scene.block_pos(0), obj=env.block)
    if not r1.success:
        return [("pick", r1)], False
    r2 = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
    return [("pick", r1), ("hand_over", r2)], r2.success and env._check_success()


def _stack(env):
    out = [("pick", pick(env, env.sim.data.body_xpos[env.cubeA_body_id], obj=env.cubeA))]
    if out[-1][1].success:
        target = env.sim.data.body_xpos[env.cubeB_body_id] + np.array([0.0, 0.0, STACK_GAP])
        out.append(("place", place(env, target, obj=env.cubeA)))
    if out[-1][1].success:
        out.append(("retreat", retreat(env)))
        for _ in range(3):
            env.step(np.zeros(env.action_dim))
    return out, out[-1][1].success and env._check_success()


TASKS = {"Lift": _lift, "HHRCHandover": _handover, "Stack": _stack}


def run(task: str, robot: str, n: int, seed: int) -> dict:
    env = _make(task, robot, seed)
    causes: Counter = Counter()
    steps = defaultdict(list)
    failed = []
    t0 = time.perf_counter()
    for i in range(n):
        env.reset()
        prims, ok = TASKS[task](env)
        for name, r in prims:
            steps[name].append(r.steps)
        steps["total"].append(sum(r.steps for _, r in prims))
        name, last = prims[-1]
        outcome = "ok" if ok else (f"{name}:{last.reason}" if not last.success else "not_success")
        causes[outcome] += 1
        if not ok:
            failed.append({"i": i, "outcome": outcome, "info": {k: v for k, v in last.info.items() if k != "phase_steps"},
                           "phase_steps": last.info.get("phase_steps")})
    env.close()
    return {
        "n": n, "success": causes.get("ok", 0), "success_rate": causes.get("ok", 0) / max(1, n),
        "failures": {k: v for k, v in causes.items() if k != "ok"},
        "steps": {k: {"mean": float(np.mean(v)), "max": int(np.max(v))} for k, v in steps.items()},
        "wall_s_per_episode": (time.perf_counter() - t0) / max(1, n),
        "failed_layouts": failed[:20],
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lift", type=int, default=200, help="Lift layouts per arm")
    ap.add_argument("--handover", type=int, default=200, help="HHRCHandover layouts per arm")
    ap.add_argument("--stack", type=int, default=100, help="Stack layouts per arm")
    ap.add_argument("--arms", nargs="*", default=list(ARMS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    sizes = {"Lift": args.lift, "HHRCHandover": args.handover, "Stack": args.stack}
    res = {"command": "benchmarks/bench_arms.py " + " ".join(argv or []), "seed": args.seed, "sizes": sizes, "arms": {}}
    for task, n in sizes.items():
        for robot in args.arms:
            if n <= 0:
                continue
            r = run(task, robot, n, args.seed)
            res["arms"].setdefault(robot, {})[task] = r
            st = ", ".join("%s %.1f/%d" % (k, v["mean"], v["max"]) for k, v in r["steps"].items())
            print(f"{task:13s} {robot:8s} {r['success']}/{n} failures {r['failures']} steps (mean/max) {st}", flush=True)
            if args.out:
                report(res, args.out, leave_out=("arms",))
    report(res, args.out, leave_out=())
    return res


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
