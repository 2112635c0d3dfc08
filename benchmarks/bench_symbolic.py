"""Steps per second of the symbolic bodies, as ratios against CartPole-v1 in the same run.

    python benchmarks/bench_symbolic.py [--seconds 3] [--batch 8192] [--out results.json]

Single environment: `gym.make("hhrc/BuildSymbolic-v0")` against
`gym.make("CartPole-v1")`, both with gymnasium's default wrappers, random legal
actions drawn in advance. Goal: one hhrc step costs no more than 3 CartPole
steps. Batched body: task-steps per second (one step of one task of the
batch). Goal: at least 1,000,000 on two cores.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import gymnasium as gym
import numpy as np

import hhrc_suite  # noqa: F401
from hhrc_suite.environments.batched import BatchedBuildEnv
from hhrc_suite.tasks import TaskDistribution


def steps_per_second(env, seconds: float, legal_actions) -> float:
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    rng = np.random.default_rng(0)
    info = {}
    while time.perf_counter() - start < seconds:
        for _ in range(200):
            action = legal_actions(env, rng, info)
            _, _, term, trunc, info = env.step(action)
            steps += 1
            if term or trunc:
                _, info = env.reset()
    return steps / (time.perf_counter() - start)


def cartpole_action(env, rng, info):
    return int(rng.integers(2))


def hhrc_action(env, rng, info):
    mask = info.get("action_mask")
    if mask is None:
        mask = env.unwrapped.game.legal_mask()
    return int(rng.choice(np.flatnonzero(mask)))


def batched_task_steps_per_second(batch: int, seconds: float) -> float:
    tasks = TaskDistribution.default().sample_many(np.random.default_rng(0), batch)
    env = BatchedBuildEnv(tasks, seed=0)
    _, mask = env.reset()
    rng = np.random.default_rng(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        # a random legal action per slot, vectorised: argmax of noise over the mask
        actions = np.argmax(np.where(mask, rng.random(mask.shape), -1.0), axis=1)
        _, _, term, trunc, mask = env.step(actions)
        steps += env.n
        if (term | trunc).all():
            _, mask = env.reset()
    return steps / (time.perf_counter() - start)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--batch", type=int, default=8192)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    cart = steps_per_second(gym.make("CartPole-v1"), args.seconds, cartpole_action)
    hhrc = steps_per_second(gym.make("hhrc/BuildSymbolic-v0"), args.seconds, hhrc_action)
    batched = batched_task_steps_per_second(args.batch, args.seconds)
    result = {
        "machine": f"{platform.machine()} {platform.processor() or ''} cores={__import__('os').cpu_count()}".strip(),
        "cartpole_steps_per_s": round(cart),
        "symbolic_steps_per_s": round(hhrc),
        "symbolic_cost_in_cartpole_steps": round(cart / hhrc, 2),
        "batched_task_steps_per_s": round(batched),
        "batched_vs_cartpole": round(batched / cart, 1),
        "batch": args.batch,
    }
    print(json.dumps(result, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(result, f, indent=1)
    return result


if __name__ == "__main__":
    main()
