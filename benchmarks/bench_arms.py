"""The primitives on every single-arm robot robosuite 1.5.2 ships, in robosuite's Lift and Stack and
in HHRCHandover: success over random layouts, failures by cause, mean/max control steps per primitive.

    nice -n 10 .venv/bin/python benchmarks/bench_arms.py --lift 200 --handover 200 --stack 100 \\
        --out benchmarks/results/arms.json

Each env gets ``apply_model_fixes`` first (a no-op where the env already applied it). Episodes:
Lift: ``pick`` the cube (success: robosuite's ``_check_success``); HHRCHandover: ``pick`` then
``hand_over`` to h1's palm (success: the env's ``_check_success``); Stack: ``pick`` cube A,
``place`` it on cube B, ``retreat`` (success: robosuite's ``_check_success``). The result file is
rewritten after every round (``--rounds``: a share of every (task, arm)), so a run cut short keeps
comparable counts for all.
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


class Tally:
    """Outcomes of one (task, arm) so far."""

    def __init__(self, task: str, robot: str, seed: int):
        t0 = time.perf_counter()
        self.task, self.env = task, _make(task, robot, seed)
        self.make_wall = time.perf_counter() - t0
        self.causes: Counter = Counter()
        self.steps = defaultdict(list)
        self.failed: list = []
        self.wall = 0.0
        self.reset_wall = 0.0
        self.n = 0

    def episodes(self, k: int) -> None:
        t0 = time.perf_counter()
        for _ in range(k):
            t1 = time.perf_counter()
            self.env.reset()  # one env per (task, arm): a new seeded layout each reset
            self.reset_wall += time.perf_counter() - t1
            prims, ok = TASKS[self.task](self.env)
            for name, r in prims:
                self.steps[name].append(r.steps)
            self.steps["total"].append(sum(r.steps for _, r in prims))
            name, last = prims[-1]
            outcome = "ok" if ok else (f"{name}:{last.reason}" if not last.success else "not_success")
            self.causes[outcome] += 1
            if not ok and len(self.failed) < 20:
                self.failed.append({"i": self.n, "outcome": outcome, "phase_steps": last.info.get("phase_steps"),
                                    "info": {k: v for k, v in last.info.items() if k != "phase_steps"}})
            self.n += 1
        self.wall += time.perf_counter() - t0

    def summary(self) -> dict:
        ok = self.causes.get("ok", 0)
        return {
            "n": self.n, "success": ok, "success_rate": ok / max(1, self.n),
            "failures": {k: v for k, v in self.causes.items() if k != "ok"},
            "steps": {k: {"mean": float(np.mean(v)), "max": int(np.max(v))} for k, v in self.steps.items()},
            "wall_s_per_episode": self.wall / max(1, self.n),
            "reset_s_per_episode": self.reset_wall / max(1, self.n),  # the rest of an episode is the primitives
            "make_s": self.make_wall,
            "failed_layouts": self.failed,
        }


def build_episodes(arms, n_tasks: int, max_steps: int, seed: int) -> dict:
    """hhrc/Build-v0 with each arm: the oracle on ``n_tasks`` tasks of the default distribution (the same
    tasks and seeds for every arm), ``max_steps`` decisions at most; physical failures per step by cause."""
    import gymnasium as gym
    from hhrc_suite.tasks.distribution import TaskDistribution
    from hhrc_suite.tasks.policies import OraclePolicy

    rng = np.random.default_rng(seed)
    tasks = [TaskDistribution.default().sample(rng) for _ in range(n_tasks)]
    out = {}
    for robot in arms:
        steps, fails, causes, t0 = 0, 0, Counter(), time.time()
        for k, task in enumerate(tasks):
            env = gym.make("hhrc/Build-v0", task=task, robot=robot)
            try:
                o, info = env.reset(seed=seed + k)
                policy = OraclePolicy()
                policy.reset()
                prng = np.random.default_rng(seed + k)
                for _ in range(max_steps):
                    a = int(policy.act(o, info["action_mask"], prng, game=env.unwrapped.game))
                    o, r, term, trunc, info = env.step(a)
                    steps += 1
                    for f in info["physics"]["failures"]:
                        fails += 1
                        causes[str(f)] += 1
                    if term or trunc:
                        break
            finally:
                env.close()
        out[robot] = {"steps": steps, "physical_failures": fails, "failures_per_step": fails / max(1, steps),
                      "causes": dict(causes), "wall_s": time.time() - t0}
        print(f"Build-v0 {robot:8s} {fails} failures in {steps} steps {dict(causes)}", flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lift", type=int, default=200, help="Lift layouts per arm")
    ap.add_argument("--handover", type=int, default=200, help="HHRCHandover layouts per arm")
    ap.add_argument("--stack", type=int, default=100, help="Stack layouts per arm")
    ap.add_argument("--arms", nargs="*", default=list(ARMS))
    ap.add_argument("--rounds", type=int, default=10, help="episodes come in this many rounds over all (task, arm)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None)
    ap.add_argument("--build", type=int, default=0, help="hhrc/Build-v0 oracle tasks per arm (after the rounds)")
    ap.add_argument("--build-steps", type=int, default=10, help="decisions per Build-v0 episode at most")
    args = ap.parse_args(argv)
    sizes = {"Lift": args.lift, "HHRCHandover": args.handover, "Stack": args.stack}
    tallies = {(t, a): Tally(t, a, args.seed) for t, n in sizes.items() if n > 0 for a in args.arms}
    res = {"command": "benchmarks/bench_arms.py " + " ".join(argv or []), "seed": args.seed, "sizes": sizes}
    # rounds over every (task, arm), so that a run cut short has comparable counts everywhere
    for k in range(args.rounds):
        for (task, robot), tally in tallies.items():
            n = sizes[task]
            tally.episodes(n * (k + 1) // args.rounds - n * k // args.rounds)
            r = tally.summary()
            res.setdefault("arms", {}).setdefault(robot, {})[task] = r
            st = ", ".join("%s %.1f/%d" % (name, v["mean"], v["max"]) for name, v in r["steps"].items())
            print(f"round {k} {task:13s} {robot:8s} {r['success']}/{r['n']} failures {r['failures']} steps (mean/max) {st}",
                  flush=True)
        res["rounds_done"] = k + 1
        if args.out:
            report(res, args.out, leave_out=("arms",))
    if args.build > 0:
        res["build"] = build_episodes(args.arms, args.build, args.build_steps, args.seed)
        if args.out:
            report(res, args.out, leave_out=("arms",))
    return res


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])
