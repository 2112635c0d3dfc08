"""Steps per second of the symbolic bodies, as ratios against CartPole-v1 in the same run.

    python benchmarks/bench_symbolic.py [--seconds 3] [--batch 8192] [--out results.json]

Single environment: `gym.make("hhrc/BuildSymbolic-v0")` against
`gym.make("CartPole-v1")`, both with gymnasium's default wrappers (and the raw
`BuildSymbolicEnv` class beside them), random legal actions from numbers drawn in
advance (in blocks of 200), resets included. Goal: one hhrc step costs no more than 3 CartPole
steps. Each round's ratio is taken in wall-clock time (the goal's measure) and in the process's CPU
time (steadier when other jobs share the cores). Batched body: task-steps per second (one step of one task of the
batch). Goal: at least 1,000,000 on two cores.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import gymnasium as gym
import numpy as np

import hhrc_suite  # noqa: F401
from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.environments.batched import BatchedBuildEnv
from hhrc_suite.environments.symbolic import BuildSymbolicEnv
from hhrc_suite.tasks import TaskDistribution


def steps_per_second(env, seconds: float, legal_actions, cpu: list | None = None) -> float:
    """Steps per second of `env` with resets; the actions' randomness is drawn in advance, in blocks.

    Appends steps per second of this process's CPU time to `cpu` (what other jobs on the box change least)."""
    env.reset(seed=0)
    steps, start, cpu_start = 0, time.perf_counter(), time.process_time()
    rng = np.random.default_rng(0)
    info = {}
    while time.perf_counter() - start < seconds:
        for u in rng.random(200).tolist():
            action = legal_actions(env, u, info)
            _, _, term, trunc, info = env.step(action)
            steps += 1
            if term or trunc:
                _, info = env.reset()
    if cpu is not None:
        cpu.append(steps / (time.process_time() - cpu_start))
    return steps / (time.perf_counter() - start)


def cartpole_action(env, u, info):
    return int(u < 0.5)


def hhrc_action(env, u, info):
    """A uniformly random legal action (info's mask), from the pre-drawn number u."""
    mask = info.get("action_mask")
    if mask is None:
        mask = env.unwrapped.game.legal_mask()
    legal = mask.nonzero()[0]
    return int(legal[int(u * len(legal))])


_BATCHED = {}


def _batched_env(batch: int) -> BatchedBuildEnv:
    if batch not in _BATCHED:  # built once: sampling 8192 tasks is not what is measured
        _BATCHED[batch] = BatchedBuildEnv(TaskDistribution.default().sample_many(np.random.default_rng(0), batch), seed=0)
    return _BATCHED[batch]


def batched_task_steps_per_second(batch: int, seconds: float, cpu: list | None = None) -> float:
    """Task-steps per second of the batched body (appends the rate per second of CPU time to `cpu`)."""
    env = _batched_env(batch)
    _, mask = env.reset()
    rng = np.random.default_rng(0)
    steps, start, cpu_start = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - start < seconds:
        # a random legal action per slot, vectorised: argmax of noise over the mask
        actions = np.argmax(np.where(mask, rng.random(mask.shape), -1.0), axis=1)
        _, _, term, trunc, mask = env.step(actions)
        steps += env.n
        if (term | trunc).all():
            _, mask = env.reset()
    if cpu is not None:
        cpu.append(steps / (time.process_time() - cpu_start))
    return steps / (time.perf_counter() - start)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=10.0, help="total per body, split over the rounds")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--batch", type=int, default=8192)
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    # Interleaved rounds: the machine's speed drifts (other jobs, frequency), so each ratio compares
    # measurements taken back to back, and the median over rounds is reported.
    carts, hhrcs, raws, batches, cart_cpu, hhrc_cpu, batch_cpu = [], [], [], [], [], [], []
    cart_env, hhrc_env = gym.make("CartPole-v1"), gym.make("hhrc/BuildSymbolic-v0")
    raw_env = BuildSymbolicEnv()  # the class without gym.make's wrappers (OrderEnforcing)
    per_round = args.seconds / args.rounds
    for _ in range(args.rounds):
        carts.append(steps_per_second(cart_env, per_round, cartpole_action, cart_cpu))
        hhrcs.append(steps_per_second(hhrc_env, per_round, hhrc_action, hhrc_cpu))
        raws.append(steps_per_second(raw_env, per_round, hhrc_action))
        batches.append(batched_task_steps_per_second(args.batch, per_round, batch_cpu))
    costs = np.array(carts) / np.array(hhrcs)
    raw_costs = np.array(carts) / np.array(raws)
    cpu_costs = np.array(cart_cpu) / np.array(hhrc_cpu)
    cart, hhrc, batched = float(np.median(carts)), float(np.median(hhrcs)), float(np.median(batches))
    result = {
        "machine": f"{platform.machine()} {platform.processor() or ''} cores={os.cpu_count()}".strip(),
        "cartpole_steps_per_s": round(cart),
        "symbolic_steps_per_s": round(hhrc),
        "symbolic_cost_in_cartpole_steps": round(float(np.median(costs)), 2),
        "symbolic_cost_range": [round(float(costs.min()), 2), round(float(costs.max()), 2)],
        "symbolic_rounds_at_most_3": int(np.sum(costs <= 3.0)),
        "symbolic_cost_cpu_time": round(float(np.median(cpu_costs)), 2),
        "symbolic_cost_cpu_time_range": [round(float(cpu_costs.min()), 2), round(float(cpu_costs.max()), 2)],
        "raw_class_cost_in_cartpole_steps": round(float(np.median(raw_costs)), 2),
        "raw_class_cost_range": [round(float(raw_costs.min()), 2), round(float(raw_costs.max()), 2)],
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "rounds": args.rounds,
        "batched_task_steps_per_s": round(batched),
        "batched_task_steps_per_cpu_s": round(float(np.median(batch_cpu))),
        "batched_vs_cartpole": round(batched / cart, 1),
        "batch": args.batch,
    }
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
