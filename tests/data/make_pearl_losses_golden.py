"""Record the first iterations' losses of a tiny PEARL trainer, every generator seeded.

    .venv/bin/python tests/data/make_pearl_losses_golden.py   # rewrites pearl_losses_golden.json

tests/test_pearl.py::test_losses_match_golden replays it: a refactor that changes what the
trainer computes (not merely how) changes these numbers. Regenerate only for a legitimate
change of the game or the algorithm, and say so in the commit message.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch

GOLDEN = Path(__file__).with_name("pearl_losses_golden.json")
ITERATIONS = 3


def tiny_config():
    from hhrc_suite.training.config import PearlConfig

    # the experiment's default architecture (color-equivariant, FiLM, slot latent), at toy sizes
    return PearlConfig(seed=7, architecture="color_equivariant", hidden_sizes=(32,), film=True, slot_latent_dim=2,
                       encoder_hidden_sizes=(32, 32), num_grad_steps_per_iteration=5, meta_batch_size=3,
                       batch_size=16, context_batch_size=8, num_tasks_per_collect=2, num_initial_episodes=1,
                       num_episodes_prior=1, num_extra_rl_episodes_posterior=1, replay_capacity_per_task=500)


def record(iterations: int = ITERATIONS) -> list[dict[str, float]]:
    """Seed torch's global generator, numpy's and Python's, build the trainer, train."""
    from hhrc_suite.tasks import TaskDistribution
    from hhrc_suite.training.pearl import PearlTrainer

    torch.manual_seed(0)
    np.random.seed(0)
    random.seed(0)
    torch.set_num_threads(1)
    tasks = TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(0), 4, "train")
    trainer = PearlTrainer(tiny_config(), tasks)
    keys = ("critic_loss", "actor_loss", "alpha", "entropy", "q_mean", "kl", "collect_return")
    return [{k: float(stats[k]) for k in keys} for stats in (trainer.train_iteration() for _ in range(iterations))]


def main() -> int:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=Path(__file__).parent).stdout.strip()
    data = {"commit": commit, "torch": torch.__version__, "numpy": np.__version__, "iterations": record()}
    GOLDEN.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {GOLDEN}: {data['iterations']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
