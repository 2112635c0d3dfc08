"""Does a policy trained on the privileged latent (`pearl.privileged_latent`) act on it?

    python benchmarks/privileged_probe.py RUN [--split validation] [--rollouts 8]

Meta-tests RUN's pearl.pt (trained with z = the task's true hidden parameters) on the split's tasks
three ways, same humans' seed: with each task's true z; with the slot part's ranks permuted among the
task's sub-goals (a wrong order pair, the same h1/h2 numbers); with z = 0. If the returns barely
differ, the heads do not use the order they are told, and the bottleneck is the RL, not the inference.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from hhrc_suite.tasks.spec import MAX_SUBGOALS  # noqa: E402
from hhrc_suite.training.experiment import load_tasks  # noqa: E402
from hhrc_suite.training.pearl import PearlTrainer  # noqa: E402
from hhrc_suite.training.scores import EVAL_SEED  # noqa: E402


def permuted(z: torch.Tensor, tasks, latent_dim: int, k: int, rng: np.random.Generator) -> torch.Tensor:
    """The slot part with each task's present slots shuffled (a derangement where the task has 2+ slots)."""
    z = z.clone()
    for i, task in enumerate(tasks):
        n = len(task.subgoals)
        slots = z[i, latent_dim:].reshape(MAX_SUBGOALS, k)
        perm = np.arange(n)
        while n > 1 and (perm == np.arange(n)).any():
            perm = rng.permutation(n)
        slots[:n] = slots[torch.as_tensor(perm)].clone()
    return z


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--split", default="validation")
    ap.add_argument("--rollouts", type=int, default=8)
    args = ap.parse_args(argv)
    run = Path(args.run)
    tasks = load_tasks(run / "tasks.json")[args.split]
    trainer = PearlTrainer.from_checkpoint(run / "pearl.pt", tasks[:1])
    if not trainer.privileged:
        raise SystemExit(f"{run}: not trained with pearl.privileged_latent")
    cfg = trainer.cfg
    true_z = trainer.true_z
    out = {}
    for name in ("true", "permuted", "zero"):
        rng = np.random.default_rng(0)
        if name == "permuted":
            trainer.true_z = lambda ts: permuted(true_z(ts), ts, cfg.latent_dim, cfg.slot_latent_dim, rng)
        elif name == "zero":
            trainer.true_z = lambda ts: torch.zeros_like(true_z(ts))
        else:
            trainer.true_z = true_z
        R = trainer.meta_test(tasks, n_context_episodes=3, n_eval_rollouts=args.rollouts, seed=EVAL_SEED)
        out[name] = {"curve": R.mean(axis=0).round(2).tolist(), "cumulative": round(float(R.sum(axis=1).mean()), 2)}
        print(name, json.dumps(out[name]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
