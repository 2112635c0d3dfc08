"""A tiny end-to-end run on the real game: PEARL learns the two-towers task well above random."""

import numpy as np
import torch

from hhrc_suite.tasks import H1Profile, OraclePolicy, RandomPolicy, TaskSpec
from hhrc_suite.tasks.episode import mean_return
from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.pearl import PearlTrainer


def test_pearl_learns_two_towers_on_the_batched_body():
    torch.manual_seed(0)
    base = TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json")
    tasks = [TaskSpec.from_dict({**base.to_dict(), "horizon": 16, "h1": h1})
             for h1 in ({"drop_repeat": 0.05, "drop_switch": 0.05}, {"drop_repeat": 0.05, "drop_switch": 0.4})]
    random_return = np.mean([mean_return(t, RandomPolicy(), 50, seed=0) for t in tasks])
    oracle_return = np.mean([mean_return(t, OraclePolicy(), 50, seed=0) for t in tasks])
    cfg = PearlConfig(seed=0, architecture="mlp", hidden_sizes=(64, 64), encoder_hidden_sizes=(64, 64),
                      num_grad_steps_per_iteration=100, meta_batch_size=2, batch_size=128, num_tasks_per_collect=2,
                      actor_lr=1e-3, critic_lr=1e-3, encoder_lr=1e-3, alpha_lr=1e-3, torch_num_threads=1)
    trainer = PearlTrainer(cfg, tasks)
    before = trainer.meta_test(tasks, 3, 4, seed=1)[:, -1].mean()
    for _ in range(6):
        trainer.train_iteration()
    after = trainer.meta_test(tasks, 3, 4, seed=1)[:, -1].mean()
    score = (after - random_return) / (oracle_return - random_return)
    assert score > 0.7, (before, after, random_return, oracle_return)
    assert after > before + 10
