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


def test_slot_latent_pearl_reads_h2s_order_from_context():
    """Three sub-goals of disjoint colors in all six orders, a steady h1: nothing in the observation
    tells which sub-goal h2 starts with, so no policy without context beats the heuristic (hand over
    a color of an open sub-goal no refusal ruled out). After context, PEARL with the slot latent must."""
    from itertools import permutations

    from hhrc_suite.tasks import HeuristicPolicy

    torch.manual_seed(0)
    base = {"name": "three", "blocks": {"red": 2, "blue": 2, "green": 2},
            "subgoals": [{"name": n, "needs": [{"colors": [c], "count": 2}]} for n, c in
                         (("a", "red"), ("b", "blue"), ("c", "green"))],
            "horizon": 16, "h1": {"drop_repeat": 0.0, "drop_switch": 0.0}}
    tasks = [TaskSpec.from_dict({**base, "order": list(order)}) for order in permutations("abc")]
    heuristic = np.mean([mean_return(t, HeuristicPolicy("repeat"), 20, seed=0) for t in tasks])
    oracle = np.mean([mean_return(t, OraclePolicy(), 5, seed=0) for t in tasks])
    cfg = PearlConfig(seed=0, architecture="color_equivariant", hidden_sizes=(32,), encoder_hidden_sizes=(32,),
                      latent_dim=2, slot_latent_dim=2, num_grad_steps_per_iteration=100, meta_batch_size=6,
                      batch_size=64, context_batch_size=16, num_tasks_per_collect=6, actor_lr=1e-3, critic_lr=1e-3,
                      encoder_lr=1e-3, alpha_lr=1e-3, torch_num_threads=1)
    trainer = PearlTrainer(cfg, tasks)
    # 20 iterations, not 12: with WAIT as a ninth action the curve was -9.3 after 12 and -6.4 to -5.6 after 16 to 24
    for _ in range(20):
        trainer.train_iteration()
    curve = trainer.meta_test(tasks, 3, 2, seed=1).mean(axis=0)
    # oracle -5.5 (6 steps, no refusal); heuristic -9.65 (refusals while it finds h2's first and second sub-goal)
    assert curve[-1] > heuristic + 0.5 * (oracle - heuristic), (curve, heuristic, oracle)
