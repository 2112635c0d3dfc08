"""Throughput of training PEARL and the non-adaptive SAC in two threads against one after the other.

    python benchmarks/bench_parallel_baseline.py [--iterations 3] [--grad-steps 60] [--out results.json]

The main job trains the SAC baseline in a second thread beside PEARL
(`ExperimentConfig.parallel_baseline`): each trainer uses one torch thread and
torch releases the GIL inside its ops. This times the default networks on the
default tasks both ways in the same process; the speed-up is the ratio.
"""

from __future__ import annotations

import argparse
import dataclasses
import threading
import time

import torch

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.training.experiment import ExperimentConfig, machine_description, sample_tasks
from hhrc_suite.training.pearl import PearlTrainer


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--grad-steps", type=int, default=60, help="gradient steps per iteration")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    cfg = ExperimentConfig()
    tasks = sample_tasks(cfg)["train"]
    pearl_cfg = dataclasses.replace(cfg.pearl, num_grad_steps_per_iteration=args.grad_steps)
    pearl = PearlTrainer(pearl_cfg, tasks)
    sac = PearlTrainer(dataclasses.replace(pearl_cfg, latent_dim=0, seed=pearl_cfg.seed + 1), tasks)
    torch.set_num_threads(1)
    pearl.train_iteration(), sac.train_iteration()  # initial collection and warm-up, not timed

    def train(trainer):
        for _ in range(args.iterations):
            trainer.train_iteration()

    def timed(fn) -> float:
        start = time.perf_counter()
        fn()
        return time.perf_counter() - start

    t_pearl, t_sac = timed(lambda: train(pearl)), timed(lambda: train(sac))

    def both():
        thread = threading.Thread(target=train, args=(sac,))
        thread.start()
        train(pearl)
        thread.join()

    t_both = timed(both)
    result = {"machine": machine_description(), "pearl_s": t_pearl, "sac_s": t_sac, "sequential_s": t_pearl + t_sac,
              "threaded_s": t_both, "speedup": (t_pearl + t_sac) / t_both, "args": vars(args)}
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
