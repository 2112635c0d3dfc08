"""Hazards to the reproducibility contract (tests/test_runs_faults.py::test_quick_seed_3_twice_gives_the_same_summary)
that a run's two threads or its process could bring in, each forced here so that it shows when it comes back."""

from __future__ import annotations

import dataclasses
import os
import random
import threading

import numpy as np
import pytest
import torch
from torch import nn

from hhrc_suite.training.experiment import quick_config, sample_tasks
from hhrc_suite.training.loop import LearnerThread, seeded_trainer
from hhrc_suite.training.scores import EVAL_SEED


def _global_generators() -> tuple:
    return torch.get_rng_state(), np.random.get_state(), random.getstate()


def test_training_and_meta_testing_draw_from_no_global_generator(one_torch_thread):
    # PEARL (main thread) and SAC (LearnerThread) train side by side: a draw from torch's, numpy's or Python's
    # global generator by either would make both runs depend on how the two threads interleave.
    cfg = quick_config(3)
    tasks = sample_tasks(cfg)
    pearl_cfg = dataclasses.replace(cfg.pearl, num_grad_steps_per_iteration=3)
    trainers = [seeded_trainer(c, tasks["train"])
                for c in (pearl_cfg, dataclasses.replace(pearl_cfg, latent_dim=0, seed=pearl_cfg.seed + 1))]
    before = _global_generators()
    for trainer in trainers:
        trainer.train_iteration()
        trainer.meta_test(tasks["heldout"][:2], seed=EVAL_SEED)
        trainer.reset_envs()
        trainer.meta_test(tasks["heldout"][:2], n_context_episodes=1, n_eval_rollouts=2)
    after = _global_generators()
    assert torch.equal(before[0], after[0]), "torch's global generator was drawn from"
    (name, keys, *rest), (name_after, keys_after, *rest_after) = before[1], after[1]
    assert name == name_after and np.array_equal(keys, keys_after) and rest == rest_after, \
        "numpy's global generator was drawn from"
    assert before[2] == after[2], "Python's random was drawn from"


def _grads(net: nn.Module, x: torch.Tensor) -> torch.Tensor:
    """One backward whose first matmuls are MKL's (no other op before them in the thread)."""
    loss = net(x).pow(2).mean()
    return torch.cat([g.flatten() for g in torch.autograd.grad(loss, list(net.parameters()))])


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: a new thread's MKL default is one thread anyway")
def test_a_learner_thread_computes_with_the_torch_threads_of_the_thread_that_started_it(one_torch_thread):
    # MKL keeps its thread count per OS thread: a thread that never set it computed its first matmuls with the
    # process default (the machine's cores), so the SAC learner's floats could depend on the machine.
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(104, 64), nn.ReLU(), nn.Linear(64, 64), nn.ReLU(), nn.Linear(64, 9))
    x = torch.randn(4, 64, 104)
    here = _grads(net, x)
    torch.set_num_threads(2)
    try:
        two = _grads(net, x)
    finally:
        torch.set_num_threads(1)
    if torch.equal(here, two):
        pytest.skip("one and two torch threads give the same bits for this step on this machine")
    box: dict = {}
    thread = LearnerThread(lambda: box.setdefault("grads", _grads(net, x)), threading.Event())
    thread.start()
    thread.join()
    assert thread.error is None, thread.error
    assert torch.equal(box["grads"], here), "the learner thread computed with other torch threads than its own"
