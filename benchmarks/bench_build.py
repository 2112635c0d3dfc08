"""HHRCBuild's env.step cost against robosuite's Lift (same process), and whole hhrc/Build-v0
episodes with the oracle policy: wall time, real-time factor (sim time / wall time), physical
failures by cause.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_build.py --episodes 3 --out benchmarks/results/build.json

Per high-level step with a legal color (a pick and a hand-over attempted) it records the block the
robot went for (fresh from the initial layout, or one the humans put back / dropped), where it lay,
and the physical failure if any; the summary gives failure rates per such step, split that way.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

import gymnasium as gym
import numpy as np
from common import report, step_cost  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.tasks.policies import HeuristicPolicy, OraclePolicy, RandomPolicy

POLICIES = {"oracle": OraclePolicy, "random": RandomPolicy, "heuristic": HeuristicPolicy}



def failure_cause(reason: str) -> str:
    """'pick:grasp_failed' stays; 'block_out_of_reach:block3' -> 'block_out_of_reach'."""
    return reason if reason.startswith(("pick:", "hand_over:")) else reason.split(":")[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="two-towers")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cost-steps", type=int, default=300, help="0: skip the env.step cost comparison")
    ap.add_argument("--policy", default="oracle", choices=sorted(POLICIES))
    ap.add_argument("--out", default="benchmarks/results/build.json")
    args = ap.parse_args(argv)

    # 1) env.step cost: HHRCBuild (its default timestep 0.004, and 0.002 like Lift) vs Lift
    cost = None
    if args.cost_steps > 0:
        kw = dict(robots="Panda", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, seed=args.seed)
        lift = robosuite.make("Lift", **kw)
        build = robosuite.make("HHRCBuild", task=args.task, **kw)
        build2 = robosuite.make("HHRCBuild", task=args.task, simulation_timestep=0.002, **kw)
        c_lift = step_cost(lift, args.cost_steps)
        c_build = step_cost(build, args.cost_steps)
        c_build2 = step_cost(build2, args.cost_steps)
        c_lift = 0.5 * (c_lift + step_cost(lift, args.cost_steps))
        for e in (lift, build, build2):
            e.close()
        cost = (c_lift, c_build, c_build2)

    # 2) whole episodes in hhrc/Build-v0
    env = gym.make("hhrc/Build-v0", task=args.task)
    episodes = []
    causes: Counter = Counter()
    attempts = {"fresh": [0, 0], "returned": [0, 0]}  # [steps with a pick attempted, failed ones]
    step_causes = {"fresh": Counter(), "returned": Counter()}
    for k in range(args.episodes):
        t = time.perf_counter()
        obs, info = env.reset(seed=args.seed + k)
        t_reset = time.perf_counter() - t
        pol, rng = POLICIES[args.policy](), np.random.default_rng(args.seed + k)
        pol.reset()
        ret, steps, fails, done, log = 0.0, 0, [], False, []
        touched: set = set()  # blocks that were in h1 and came back (refused / dropped / returned)
        while not done:
            a = pol.act(obs, info["action_mask"], rng, game=env.unwrapped.game)
            obs, r, term, trunc, info = env.step(a)
            ret += r
            steps += 1
            done = term or trunc
            prims = info["physics"]["primitives"]
            failure = info["physical_failure"]
            if failure:
                fails.append(failure)
                causes[failure_cause(failure)] += 1
            if "block" in prims:
                kind = "returned" if prims["block"]["index"] in touched else "fresh"
                attempts[kind][0] += 1
                if failure:
                    attempts[kind][1] += 1
                    step_causes[kind][failure_cause(failure)] += 1
                log.append({"step": steps, "color": int(a), "kind": kind, "outcome": info["outcome"],
                            "failure": failure, **{n: prims[n] for n in ("block", "pick", "hand_over") if n in prims}})
            for _, ev, i in env.unwrapped.sim_env.game_log:
                if ev.outcome_name != "placed":
                    touched.add(int(i))
            touched |= {int(j) for j in np.flatnonzero(info["physics"]["block_state"] == 1)}
        wall = time.perf_counter() - t
        sim_time = float(env.unwrapped.sim_env.cur_time)
        episodes.append({
            "seed": args.seed + k, "return": ret, "theoretical_max": info["theoretical_max"], "steps": steps,
            "terminated": bool(term), "truncated": bool(trunc), "wall_s": wall, "reset_s": t_reset,
            "sim_time_s": sim_time, "real_time_factor": sim_time / wall, "physical_failures": fails,
            "failed_steps": [x for x in log if x["failure"]],
        })
        print(f"episode {k}: return {ret:.2f} steps {steps} wall {wall:.1f}s sim {sim_time:.1f}s failures {fails}",
              flush=True)
        for x in log:
            if x["failure"]:
                print("   ", json.dumps(x), flush=True)
    env.close()
    n_att = sum(v[0] for v in attempts.values())
    n_fail = sum(v[1] for v in attempts.values())
    res = {"task": args.task, "policy": args.policy}
    if cost is not None:
        c_lift, c_build, c_build2 = cost
        res.update({
            "step_cost_s": {"lift": c_lift, "hhrc_build_dt0.004": c_build, "hhrc_build_dt0.002": c_build2},
            "step_cost_ratio_vs_lift": {"dt0.004": c_build / c_lift, "dt0.002": c_build2 / c_lift},
            "note": "per env.step (one control step at 20 Hz); Lift uses dt 0.002. Goal: ratio <= 1.3",
        })
    res.update({
        "episodes": episodes,
        "episode_wall_s_mean": float(np.mean([e["wall_s"] for e in episodes])),
        "real_time_factor_mean": float(np.mean([e["real_time_factor"] for e in episodes])),
        "terminated": sum(e["terminated"] for e in episodes),
        "truncated": sum(e["truncated"] for e in episodes),
        "high_level_steps": sum(e["steps"] for e in episodes),
        "failure_counts": dict(causes),
        "failures_per_step": sum(causes.values()) / max(1, sum(e["steps"] for e in episodes)),
        "pick_attempts": {k: v[0] for k, v in attempts.items()},
        "failed_attempts": {k: v[1] for k, v in attempts.items()},
        "failure_rate_per_attempt": {
            "all": n_fail / max(1, n_att),
            **{k: v[1] / max(1, v[0]) for k, v in attempts.items()},
        },
        "failure_causes_per_attempt_kind": {k: dict(v) for k, v in step_causes.items()},
    })
    report(res, args.out, leave_out=("episodes",))


if __name__ == "__main__":
    main()
