"""The slot-structured latent: per-slot factors read from real game transitions, equivariance over
slots, and a PEARL trainer that carries it through training, meta-test and checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hhrc_suite.tasks import TaskDistribution
from hhrc_suite.tasks import observation as ob
from hhrc_suite.tasks.episode import new_game
from hhrc_suite.tasks.game import PLACED
from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.encoder import SlotFactors, make_context
from hhrc_suite.training.pearl import CheckpointError, PearlTrainer

pytestmark = pytest.mark.usefixtures("one_torch_thread")  # fixture in conftest.py

N_ACTIONS = ob.MAX_COLORS


def played_transitions(spec, seed=0):
    """(obs, action, reward, next_obs, events) of one episode that always hands over a fitting color."""
    game = new_game(spec, np.random.default_rng(seed))
    obs, actions, rewards, next_obs, events = [], [], [], [], []
    while not game.over:
        legal = np.flatnonzero(game.legal_mask())
        fitting = [c for c in legal if game.fits(int(c))]
        color = int(fitting[0] if fitting else legal[0])
        obs.append(ob.encode(game))
        reward, event = game.step(color)
        actions.append(color), rewards.append(reward), next_obs.append(ob.encode(game)), events.append(event)
    return (torch.as_tensor(np.stack(obs)), torch.as_tensor(actions), torch.as_tensor(rewards, dtype=torch.float32),
            torch.as_tensor(np.stack(next_obs)), events)


@pytest.fixture(scope="module")
def spec():
    dist = TaskDistribution.named("hhrc-v1")
    rng = np.random.default_rng(5)
    return next(t for t in dist.sample_many(rng, 30, "train") if len(t.subgoals) >= 3)


def test_slot_inputs_show_where_a_block_went_and_how_far_h2_is(spec):
    """The known answer: a placement into slot s while m sub-goals are done shows, in slot s's view
    only, a rise in progress, 'accepts the color handed over' and done share m / MAX_SUBGOALS."""
    obs, action, reward, next_obs, events = played_transitions(spec)
    ctx = make_context(obs, action, reward, next_obs, N_ACTIONS)
    inputs = SlotFactors(ob.OBS_DIM, N_ACTIONS, 2, (8,)).inputs(ctx)  # (N, S, 15)
    assert inputs.shape == (len(events), ob.MAX_SUBGOALS, SlotFactors.N_INPUTS)
    done_before = 0
    for n, event in enumerate(events):
        if event.outcome != PLACED:
            continue
        progress_before, progress_after = inputs[n, :, 2], inputs[n, :, 6 + 2]
        rose = (progress_after > progress_before).nonzero().flatten().tolist()
        assert rose == [event.subgoal]
        assert inputs[n, event.subgoal, 10] == 1.0  # the slot accepted the color handed over
        assert inputs[n, event.subgoal, 11] == pytest.approx(done_before / ob.MAX_SUBGOALS)
        assert inputs[n, event.subgoal, 12] == 1.0  # outcome one-hot: placed
        done_before += int(event.completed_subgoal)
    assert done_before == len(spec.subgoals)


def test_slot_factors_are_equivariant_under_slot_permutations(spec):
    from test_networks import permute_slots  # tests/ is on sys.path (pytest prepend mode)

    torch.manual_seed(0)
    factors = SlotFactors(ob.OBS_DIM, N_ACTIONS, 2, (16,))
    obs, action, reward, next_obs, _ = played_transitions(spec)
    perm = np.array([3, 1, 0, 2])
    mu, var = factors(make_context(obs, action, reward, next_obs, N_ACTIONS))
    obs_p = torch.as_tensor(permute_slots(obs.numpy(), perm))
    next_p = torch.as_tensor(permute_slots(next_obs.numpy(), perm))
    mu_p, var_p = factors(make_context(obs_p, action, reward, next_p, N_ACTIONS))
    k = 2
    torch.testing.assert_close(mu_p.reshape(-1, 4, k)[:, perm], mu.reshape(-1, 4, k))
    torch.testing.assert_close(var_p.reshape(-1, 4, k)[:, perm], var.reshape(-1, 4, k))


def test_slot_latent_needs_next_obs_and_sizes_z():
    with pytest.raises(ValueError, match="use_next_obs_in_context"):
        PearlConfig(slot_latent_dim=2, use_next_obs_in_context=False)
    with pytest.raises(ValueError, match="slot_latent_dim"):
        PearlConfig(slot_latent_dim=-1)
    assert PearlConfig(latent_dim=5, slot_latent_dim=2).z_dim == 5 + ob.MAX_SUBGOALS * 2
    assert PearlConfig(latent_dim=0, slot_latent_dim=2).z_dim == 0  # the non-adaptive baseline: no z at all


def tiny_cfg(**kw):
    base = dict(seed=0, architecture="color_equivariant", hidden_sizes=(16,), encoder_hidden_sizes=(16,),
                latent_dim=3, slot_latent_dim=2, meta_batch_size=2, batch_size=16, context_batch_size=8,
                num_grad_steps_per_iteration=3, num_tasks_per_collect=2, num_initial_episodes=1)
    base.update(kw)
    return PearlConfig(**base)


@pytest.mark.parametrize("architecture", ["color_equivariant", "mlp"])  # the MLP reads z as plain inputs
def test_trainer_with_slot_latent_trains_meta_tests_and_round_trips(tmp_path, architecture):
    tasks = TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(0), 3, "train")
    trainer = PearlTrainer(tiny_cfg(architecture=architecture), tasks)
    assert trainer.encoder.latent_dim == 3 + ob.MAX_SUBGOALS * 2
    before = [p.detach().clone() for p in trainer.encoder.slots.parameters()]
    stats = trainer.train_iteration()
    assert np.isfinite(stats["critic_loss"]) and stats["kl"] > 0
    # the slot factors are trained (by the critic's loss and the KL)
    assert any(not torch.equal(b, p) for b, p in zip(before, trainer.encoder.slots.parameters()))
    curve = trainer.meta_test(tasks[:2], n_context_episodes=1)
    assert curve.shape == (2, 2) and np.all(curve < 0)
    path = tmp_path / "pearl.pt"
    trainer.save_checkpoint(path)
    other = PearlTrainer.from_checkpoint(path, tasks)
    for k, v in trainer.encoder.state_dict().items():
        assert torch.equal(v, other.encoder.state_dict()[k])
    with pytest.raises(CheckpointError, match="slot_latent_dim"):
        PearlTrainer(tiny_cfg(architecture=architecture, slot_latent_dim=1), tasks).load_checkpoint(path)


def test_eval_prior_mean_acts_on_z_zero_in_the_first_episode():
    import dataclasses

    tasks = TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(0), 2, "train")
    trainer = PearlTrainer(tiny_cfg(), tasks)
    seen = []
    rollout = trainer.rollout
    trainer.rollout = lambda env, z, **kw: (seen.append(z.clone()), rollout(env, z, **kw))[1]
    trainer.meta_test(tasks, 1)  # default: PEARL's prior sample, then the posterior
    assert seen[0].abs().sum() > 0 and seen[1].abs().sum() > 0
    seen.clear()
    trainer.cfg = dataclasses.replace(trainer.cfg, eval_prior_mean=True)
    trainer.meta_test(tasks, 1)
    assert torch.equal(seen[0], torch.zeros(2, trainer.cfg.z_dim))  # the prior mean
    assert seen[1].abs().sum() > 0  # after context: a posterior sample, as before


def test_privileged_z_holds_each_slots_rank_in_both_orders_and_the_humans_numbers():
    """The diagnostic latent: slot s's entries are its rank (+1, over the sub-goal count) in h2's order
    and alt order; the flat part is loyalty, pickiness, then h1's profile (rates / 5)."""
    from hhrc_suite.training.encoder import privileged_z

    tasks = TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(3), 12, "train")
    z = privileged_z(tasks, 8, 2, ob.MAX_SUBGOALS)
    assert z.shape == (12, 8 + ob.MAX_SUBGOALS * 2)
    for task, row in zip(tasks, z):
        n = len(task.subgoals)
        slots = row[8:].reshape(ob.MAX_SUBGOALS, 2)
        for s, sg in enumerate(task.subgoals):
            assert slots[s, 0] == pytest.approx((task.order.index(sg.name) + 1) / n)
            alt = task.h2.alt_order if task.h2 is not None else task.order
            assert slots[s, 1] == pytest.approx((alt.index(sg.name) + 1) / n)
        assert torch.all(slots[n:] == 0)  # absent slots
        loyalty = task.h2.loyalty if task.h2 is not None else 1.0
        assert row[0] == pytest.approx(loyalty) and row[3] == pytest.approx(task.h1.drop_switch)
        assert row[6] == pytest.approx(task.h1.fatigue / 5) and row[7] == pytest.approx(task.h1.confusion / 5)
    assert torch.equal(privileged_z(tasks, 3, 1, ob.MAX_SUBGOALS)[:, :3], z[:, :3])  # cut, same order
    assert torch.equal(privileged_z(tasks, 3, 1, ob.MAX_SUBGOALS)[:, 3:], z[:, 8::2])  # the order only


def test_privileged_trainer_acts_and_trains_on_the_true_z_without_an_encoder():
    tasks = TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(0), 3, "train")
    trainer = PearlTrainer(tiny_cfg(privileged_latent=True), tasks)
    assert trainer.encoder is None and trainer.privileged
    seen = []
    rollout = trainer.rollout
    trainer.rollout = lambda env, z, **kw: (seen.append(z.clone()), rollout(env, z, **kw))[1]
    stats = trainer.train_iteration()
    assert np.isfinite(stats["critic_loss"]) and "kl" not in stats
    assert seen and all(z.shape[1] == trainer.cfg.z_dim for z in seen)
    for z in seen:  # each collection's z is the true z of the tasks collected, never a sample
        assert any(torch.equal(z, trainer.true_z([tasks[i] for i in ids]))
                   for ids in __import__("itertools").permutations(range(3), len(z)))
    seen.clear()
    trainer.meta_test(tasks[:2], n_context_episodes=2)
    assert len(seen) == 3 and all(torch.equal(z, trainer.true_z(tasks[:2])) for z in seen)
    # off by default, and ignored by the non-adaptive learner (latent_dim 0)
    assert not PearlConfig().privileged_latent
    assert not PearlTrainer(tiny_cfg(privileged_latent=True, latent_dim=0), tasks).privileged


def test_encoder_without_flat_inference_keeps_the_flat_part_at_the_prior_and_infers_the_slots(spec):
    from hhrc_suite.training.encoder import ContextEncoder, context_dim

    obs, action, reward, next_obs, _ = played_transitions(spec)
    ctx = make_context(obs, action, reward, next_obs, N_ACTIONS)
    torch.manual_seed(0)
    slots = SlotFactors(ob.OBS_DIM, N_ACTIONS, 2, (8,))
    enc = ContextEncoder(context_dim(ob.OBS_DIM, N_ACTIONS, True), 3, (8,), slots, infer_flat=False)
    assert enc.net is None and enc.latent_dim == 3 + ob.MAX_SUBGOALS * 2
    mu, var = enc(ctx)
    assert torch.equal(mu[:3], torch.zeros(3)) and torch.equal(var[:3], torch.ones(3))  # whatever the context
    assert (var[3:] < 1).all() and mu[3:].abs().sum() > 0  # the slot part: the product of its factors
    ref_mu, ref_var = enc.slots(ctx)
    from hhrc_suite.training.encoder import product_of_gaussians

    slot_mu, slot_var = product_of_gaussians(ref_mu, ref_var)
    assert torch.allclose(mu[3:], slot_mu) and torch.allclose(var[3:], slot_var)
    with pytest.raises(ValueError, match="infer_flat"):
        ContextEncoder(10, 3, (8,), None, infer_flat=False)
    with pytest.raises(ValueError, match="infer_flat_latent"):
        PearlConfig(slot_latent_dim=0, infer_flat_latent=False)
    tasks = TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(0), 3, "train")
    trainer = PearlTrainer(tiny_cfg(infer_flat_latent=False), tasks)
    stats = trainer.train_iteration()
    assert np.isfinite(stats["critic_loss"]) and trainer.encoder.net is None


def test_slot_decoder_targets_the_slot_a_block_went_into_and_trains_the_slot_factors(spec):
    from hhrc_suite.training.encoder import SlotDecoder

    obs, action, reward, next_obs, events = played_transitions(spec)
    ctx = make_context(obs, action, reward, next_obs, N_ACTIONS)
    slots = SlotFactors(ob.OBS_DIM, N_ACTIONS, 2, (8,))
    inputs = slots.inputs(ctx).unsqueeze(0)  # (1, N, S, 15): one task
    dec = SlotDecoder(2)
    _, target, weight = dec.logits_and_target(inputs, torch.zeros(1, ob.MAX_SUBGOALS * 2))
    for n, event in enumerate(events):
        if event.outcome == PLACED:  # the known answer: the block went into event.subgoal, into no other slot
            assert target[0, n].nonzero().flatten().tolist() == [event.subgoal]
            assert weight[0, n, event.subgoal] == 1.0
    # the loss reaches the slot factors through z, and a few steps of Adam lower it
    from hhrc_suite.training.encoder import product_of_gaussians

    opt = torch.optim.Adam(list(slots.parameters()) + list(dec.parameters()), lr=1e-2)
    losses = []
    for _ in range(150):
        mu, var = product_of_gaussians(*slots(ctx))
        loss = dec.loss(inputs, mu.unsqueeze(0))
        opt.zero_grad()
        loss.backward()
        assert any(p.grad is not None and p.grad.abs().sum() > 0 for p in slots.parameters())
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.5 * losses[0]
    with pytest.raises(ValueError, match="decoder_lambda"):
        PearlConfig(slot_latent_dim=0, decoder_lambda=1.0)
    tasks = TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(0), 3, "train")
    trainer = PearlTrainer(tiny_cfg(decoder_lambda=1.0), tasks)
    assert any(p is q for p in trainer.encoder.decoder.parameters()
               for group in trainer.encoder_opt.param_groups for q in group["params"])
    stats = trainer.train_iteration()
    assert np.isfinite(stats["decoder_loss"]) and stats["decoder_loss"] > 0
