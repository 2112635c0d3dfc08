"""Helpers shared by the benchmark scripts (run them as `python benchmarks/NAME.py`)."""

import time

import numpy as np


def step_cost(env, n_steps: int) -> float:
    """Mean seconds per env.step with zero actions (after a reset)."""
    env.reset()
    a = np.zeros(env.action_dim)
    t = time.perf_counter()
    for _ in range(n_steps):
        env.step(a)
    return (time.perf_counter() - t) / n_steps
