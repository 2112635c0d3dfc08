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


def step_cost(env, n_steps: int, clock=time.perf_counter) -> float:
    """Mean seconds per env.step with zero actions (after a reset), by ``clock`` (wall time by default)."""
    env.reset()
    a = np.zeros(env.action_dim)
    t = clock()
    for _ in range(n_steps):
        env.step(a)
    return (clock() - t) / n_steps


_REFERENCE_ENV = []


def speed_reference(n_steps: int = 100) -> float:
    """Seconds of CPU per control step of robosuite's own Lift (Panda, OSC, zero action) on this process: a fixed
    workload of the same kinds (MuJoCo substeps, robosuite's Python) measured beside a timed run, so that two
    tables run on days when the box ran at different speeds compare as ratios (the env is built once per process)."""
    if not _REFERENCE_ENV:
        import robosuite

        _REFERENCE_ENV.append(robosuite.make("Lift", robots="Panda", has_renderer=False, has_offscreen_renderer=False,
                                             use_camera_obs=False, ignore_done=True))
    return step_cost(_REFERENCE_ENV[0], n_steps, clock=time.process_time)
