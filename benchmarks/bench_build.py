"""HHRCBuild's env.step cost against robosuite's Lift (same process), and whole hhrc/Build-v0
episodes with the oracle policy: wall time, real-time factor (sim time / wall time), physical
failures by cause.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_build.py --episodes 3 --out benchmarks/results/build.json
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.tasks.policies import OraclePolicy


def step_cost(env, n_steps: int) -> float:
    env.reset()
    a = np.zeros(env.action_dim)
    t = time.perf_counter()
    for _ in range(n_steps):
        env.step(a)
    return (time.perf_counter() - t) / n_steps


def failure_cause(reason: str) -> str:
    """'pick:grasp_failed' stays; 'block_out_of_reach:block3' -> 'block_out_of_reach'."""
    return reason if reason.startswith(("pick:", "hand_over:")) else reason.split(":")[0]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="two-towers")
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cost-steps", type=int, default=300)
    ap.add_argument("--out", default="benchmarks/results/build.json")
    args = ap.parse_args(argv)

    # 1) env.step cost: HHRCBuild (its default timestep 0.004, and 0.002 like Lift) vs Lift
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

    # 2) whole episodes in hhrc/Build-v0 with the oracle
    env = gym.make("hhrc/Build-v0", task=args.task)
    episodes = []
    causes: Counter = Counter()
    for k in range(args.episodes):
        t = time.perf_counter()
        obs, info = env.reset(seed=args.seed + k)
        t_reset = time.perf_counter() - t
        pol, rng = OraclePolicy(), np.random.default_rng(k)
        ret, steps, fails, done = 0.0, 0, [], False
        while not done:
            a = pol.act(obs, info["action_mask"], rng, game=env.unwrapped.game)
            obs, r, term, trunc, info = env.step(a)
            ret += r
            steps += 1
            done = term or trunc
            if info["physical_failure"]:
                fails.append(info["physical_failure"])
                causes[failure_cause(info["physical_failure"])] += 1
        wall = time.perf_counter() - t
        sim_time = float(env.unwrapped.sim_env.cur_time)
        episodes.append({
            "seed": args.seed + k, "return": ret, "theoretical_max": info["theoretical_max"], "steps": steps,
            "terminated": bool(term), "truncated": bool(trunc), "wall_s": wall, "reset_s": t_reset,
            "sim_time_s": sim_time, "real_time_factor": sim_time / wall, "physical_failures": fails,
        })
        print(f"episode {k}: return {ret:.2f} steps {steps} wall {wall:.1f}s sim {sim_time:.1f}s failures {fails}")
    env.close()
    res = {
        "task": args.task,
        "step_cost_s": {"lift": c_lift, "hhrc_build_dt0.004": c_build, "hhrc_build_dt0.002": c_build2},
        "step_cost_ratio_vs_lift": {"dt0.004": c_build / c_lift, "dt0.002": c_build2 / c_lift},
        "note": "per env.step (one control step at 20 Hz); Lift uses dt 0.002. Goal: ratio <= 1.3",
        "episodes": episodes,
        "episode_wall_s_mean": float(np.mean([e["wall_s"] for e in episodes])),
        "real_time_factor_mean": float(np.mean([e["real_time_factor"] for e in episodes])),
        "terminated": sum(e["terminated"] for e in episodes),
        "failure_counts": dict(causes),
        "failures_per_step": sum(causes.values()) / max(1, sum(e["steps"] for e in episodes)),
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=1) + "\n")
    print(json.dumps({k: v for k, v in res.items() if k != "episodes"}, indent=1))


if __name__ == "__main__":
    main()
