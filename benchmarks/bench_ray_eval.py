"""Physics meta-test over Ray workers against the same meta-test in one process: speed-up, same returns.

    python benchmarks/bench_ray_eval.py [--run RUN] [--n-tasks 2] [--workers 2] [--out benchmarks/results/ray_eval.json]

Both evaluate the same checkpoint on the same held-out tasks in the physics body
(`hhrc/Build-v0`, MuJoCo), each task on its own streams from (seed, task index)
(`ray_eval.per_task_meta_test`): serially in this process, then over
``--workers`` Ray actors, each holding its own MuJoCo scene. The parallel time
includes starting the actors (a fresh process each: imports, scene build), not
`ray.init` (reported apart: a sweep or a session pays it once). Goal (issue #9):
speed-up >= 1.7 with 2 workers on 2 cores, identical returns. Without --run a
checkpoint of one PEARL iteration is made here (the speed of a meta-test does
not need a good policy). The load average before and after each part is
recorded: on a shared machine the ratio is only as good as the quiet it had.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

from hhrc_suite.tasks import TaskDistribution
from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.experiment import load_tasks
from hhrc_suite.training.loop import EVAL_SEED
from hhrc_suite.training.pearl import PearlTrainer
from hhrc_suite.training.ray_eval import per_task_meta_test
from hhrc_suite.training.ray_support import start_ray


def tiny_checkpoint(folder: Path, tasks) -> Path:
    cfg = PearlConfig(seed=0, architecture="mlp", hidden_sizes=(64,), encoder_hidden_sizes=(64,),
                      num_grad_steps_per_iteration=5, meta_batch_size=2, batch_size=32, context_batch_size=16,
                      num_tasks_per_collect=2)
    trainer = PearlTrainer(cfg, tasks)
    trainer.train_iteration()
    path = folder / "pearl.pt"
    trainer.save_checkpoint(path)
    return path


def timed(label: str, fn) -> tuple[dict, dict]:
    load_before = os.getloadavg()[0]
    start = time.perf_counter()
    result = fn()
    wall = time.perf_counter() - start
    print(f"{label}: {wall:.1f} s")
    return result, {"wall_s": wall, "load_avg_1min_before": load_before, "load_avg_1min_after": os.getloadavg()[0]}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", type=Path, help="a run folder (default: a one-iteration checkpoint made here)")
    parser.add_argument("--n-tasks", type=int, default=2)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--temperature", type=float, default=None, help="meta-test action temperature")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/ray_eval.json"))
    args = parser.parse_args(argv)
    settings = {} if args.temperature is None else {"eval_temperature": args.temperature}
    with tempfile.TemporaryDirectory() as tmp:
        if args.run:
            ckpt, tasks = args.run / "pearl.pt", load_tasks(args.run / "tasks.json")["heldout"][: args.n_tasks]
        else:
            tasks = TaskDistribution.default().sample_many(np.random.default_rng(0), args.n_tasks, "heldout")
            ckpt = tiny_checkpoint(Path(tmp), tasks)
        _, init = timed("ray.init", lambda: start_ray(num_cpus=args.workers, quiet=True))
        common = dict(backend="physics", settings=settings, rollouts=1, seed=EVAL_SEED)
        serial, t_serial = timed("serial", lambda: per_task_meta_test(ckpt, tasks, workers=1, **common))
        parallel, t_par = timed(f"{args.workers} Ray workers",
                                lambda: per_task_meta_test(ckpt, tasks, workers=args.workers, **common))
    speedup = t_serial["wall_s"] / t_par["wall_s"]
    identical = bool(np.array_equal(serial["returns"], parallel["returns"]))
    result = {
        "command": "python benchmarks/bench_ray_eval.py" + (f" --run {args.run}" if args.run else "")
                   + f" --n-tasks {args.n_tasks} --workers {args.workers}",
        "machine": f"{os.cpu_count()} cores, no GPU",
        "checkpoint": str(args.run or "one-iteration PEARL checkpoint made by the benchmark"),
        "n_tasks": len(tasks), "workers": parallel["workers"], "executor": parallel["executor"],
        "episodes_per_task": len(serial["returns"][0]),
        "high_level_steps": serial["high_level_steps"],
        "ray_init": init, "serial": t_serial, "parallel": t_par,
        "speedup": speedup, "identical_returns": identical,
        "physical_failures": {"serial": len(serial["physical_failures"]),
                              "parallel": len(parallel["physical_failures"])},
        "returns_serial": serial["returns"].tolist(), "returns_parallel": parallel["returns"].tolist(),
        "goal_speedup_1.7_and_identical": identical and speedup >= 1.7,
        "note": "the load averages say how busy the machine was: other jobs on a 2-core box lower the ratio",
    }
    report(result, args.out, leave_out=("returns_serial", "returns_parallel"))
    return result


if __name__ == "__main__":
    main()
