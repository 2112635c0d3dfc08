"""Helpers shared by the benchmark scripts (run them as `python benchmarks/NAME.py`)."""

import json
import time
from pathlib import Path

import numpy as np


def report(result: dict, out=None, leave_out: tuple[str, ...] = ()) -> None:
    """Print a benchmark's result as JSON (without the bulky keys in ``leave_out``) and, when ``out``
    is given, write all of it there (creating its folder)."""
    print(json.dumps({k: v for k, v in result.items() if k not in leave_out}, indent=1, default=float))
    if out:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(result, indent=1, default=float) + "\n")


def step_cost(env, n_steps: int) -> float:
    """Mean seconds per env.step with zero actions (after a reset)."""
    env.reset()
    a = np.zeros(env.action_dim)
    t = time.perf_counter()
    for _ in range(n_steps):
        env.step(a)
    return (time.perf_counter() - t) / n_steps
