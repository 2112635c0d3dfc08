"""Discrete SAC: masked policy, critic target, actor and temperature losses, Polyak, learning."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.networks import polyak_update, with_latent
from hhrc_suite.training.pearl import PearlTrainer
from hhrc_suite.training.sac import (
    DiscreteSAC,
    actor_loss_fn,
    entropy,
    masked_log_softmax,
    soft_critic_target,
    target_entropy,
)

pytestmark = pytest.mark.usefixtures("one_torch_thread")  # fixture in conftest.py


# ----------------------------------------------------------------------------------------------
# mask
# ----------------------------------------------------------------------------------------------


def test_illegal_actions_get_exactly_zero_probability():
    logits = torch.tensor([[5.0, 1.0, -2.0, 9.0], [0.0, 0.0, 0.0, 0.0]])
    mask = torch.tensor([[True, False, True, False], [False, False, True, False]])
    probs, log_probs = masked_log_softmax(logits, mask)
    assert torch.all(probs[~mask] == 0.0)
    assert torch.all(log_probs[~mask] == 0.0)
    assert torch.allclose(probs.sum(-1), torch.ones(2))
    assert probs[1, 2] == 1.0
    # legal part equals the softmax over legal logits only
    assert torch.allclose(probs[0, [0, 2]], torch.softmax(torch.tensor([5.0, -2.0]), 0))


@pytest.mark.parametrize("n_legal", [1, 2, 3, 5])
def test_entropy_of_uniform_logits_is_log_n_legal(n_legal):
    n_actions = 6
    mask = torch.zeros(1, n_actions, dtype=torch.bool)
    mask[0, :n_legal] = True
    probs, log_probs = masked_log_softmax(torch.zeros(1, n_actions), mask)
    assert entropy(probs, log_probs).item() == pytest.approx(math.log(n_legal), abs=1e-6)
    assert target_entropy(mask, 0.6).item() == pytest.approx(0.6 * math.log(n_legal), abs=1e-6)


def test_masked_gradients_are_finite():
    logits = torch.randn(3, 4, requires_grad=True)
    mask = torch.tensor([[True, False, True, False], [True, True, True, True], [False, False, False, True]])
    probs, log_probs = masked_log_softmax(logits, mask)
    (probs * (log_probs - torch.randn(3, 4))).sum().backward()
    assert torch.isfinite(logits.grad).all()
    assert torch.all(logits.grad[~mask] == 0.0)


def test_all_masked_row_raises():
    mask = torch.tensor([[True, False], [False, False]])
    with pytest.raises(ValueError, match="no legal action"):
        masked_log_softmax(torch.zeros(2, 2), mask)


def test_act_never_picks_an_illegal_action():
    cfg = PearlConfig(architecture="mlp", hidden_sizes=(8,), latent_dim=0)
    sac = DiscreteSAC(obs_dim=3, n_actions=5, cfg=cfg)
    with torch.no_grad():  # make the illegal action by far the most attractive
        sac.actor[-1].bias.copy_(torch.tensor([0.0, 0.0, 50.0, 0.0, 0.0]))
    obs = torch.randn(2000, 3)
    mask = torch.rand(2000, 5) < 0.5
    mask[:, 2] = False
    mask[torch.arange(2000), torch.randint(0, 2, (2000,))] = True  # >= 1 legal per row
    g = torch.Generator().manual_seed(0)
    for det in (False, True):
        a = sac.act(obs, mask, deterministic=det, generator=g)
        assert mask[torch.arange(2000), a].all()


def test_act_temperature_sharpens_the_policy_as_softmax_of_scaled_logits():
    cfg = PearlConfig(architecture="mlp", hidden_sizes=(8,), latent_dim=0)
    sac = DiscreteSAC(obs_dim=3, n_actions=3, cfg=cfg)
    with torch.no_grad():  # logits (0, log 2, 0) whatever the observation; action 2 illegal
        sac.actor[-1].weight.zero_()
        sac.actor[-1].bias.copy_(torch.tensor([0.0, math.log(2.0), 0.0]))
    n = 20_000
    obs, mask = torch.zeros(n, 3), torch.tensor([[True, True, False]]).expand(n, 3)
    g = torch.Generator().manual_seed(0)
    # softmax over the legal pair: T=1 -> p(1) = 2/3; T=0.5 -> logits doubled -> 4/5; T=0 -> argmax
    for temperature, p1 in ((1.0, 2 / 3), (0.5, 4 / 5)):
        a = sac.act(obs, mask, generator=g, temperature=temperature)
        assert not (a == 2).any()
        assert abs((a == 1).float().mean().item() - p1) < 0.015
    assert (sac.act(obs, mask, temperature=0.0) == 1).all()
    with pytest.raises(ValueError, match="temperature"):
        sac.act(obs, mask, temperature=-0.1)


def test_with_latent_broadcasts_one_z_per_task():
    obs = torch.zeros(3, 4, 2)
    z = torch.arange(6.0).reshape(3, 2)
    x = with_latent(obs, z)
    assert x.shape == (3, 4, 4)
    assert torch.equal(x[:, 2, 2:], z)
    assert with_latent(obs, None) is obs


# ----------------------------------------------------------------------------------------------
# losses on hand-computed cases
# ----------------------------------------------------------------------------------------------

# 2 actions: pi(s') = (1/4, 3/4), Q1'(s') = (1, 2), Q2'(s') = (3, 0) -> min = (1, 0), alpha = 0.5
# V(s') = 1/4 (1 - 0.5 ln 1/4) + 3/4 (0 - 0.5 ln 3/4) = 0.25 + 0.125 ln 4 + 0.375 ln(4/3)
V_NEXT = 0.25 + 0.125 * math.log(4) + 0.375 * math.log(4 / 3)


def test_critic_target_hand_computed_two_actions():
    p = torch.tensor([[0.25, 0.75], [0.25, 0.75]])
    y = soft_critic_target(
        reward=torch.tensor([1.0, 1.0]), done=torch.tensor([0.0, 1.0]),
        next_probs=p, next_log_probs=p.log(),
        next_q1=torch.tensor([[1.0, 2.0]] * 2), next_q2=torch.tensor([[3.0, 0.0]] * 2),
        alpha=0.5, gamma=0.5,
    )
    assert y[0].item() == pytest.approx(1.0 + 0.5 * V_NEXT, abs=1e-6)  # = 1.26558...
    assert y[1].item() == pytest.approx(1.0, abs=1e-7)  # terminal: no bootstrap


def test_critic_target_ignores_illegal_next_actions():
    probs, log_probs = masked_log_softmax(torch.zeros(1, 2), torch.tensor([[True, False]]))
    y = soft_critic_target(torch.tensor([0.0]), torch.tensor([0.0]), probs, log_probs,
                           torch.tensor([[2.0, 1e6]]), torch.tensor([[3.0, 1e6]]), alpha=0.5, gamma=1.0)
    assert y.item() == pytest.approx(2.0)  # only the legal action, log pi = 0


def _constant_net(net: nn.Sequential, values) -> None:
    """Make an MLP output a constant vector: zero the last layer's weights, set its bias."""
    with torch.no_grad():
        net[-1].weight.zero_()
        net[-1].bias.copy_(torch.as_tensor(values, dtype=torch.float32))


def test_discrete_sac_critic_loss_wiring_matches_hand_value():
    cfg = PearlConfig(architecture="mlp", hidden_sizes=(4,), latent_dim=0, gamma=0.5, reward_scale=2.0, initial_alpha=0.5)
    sac = DiscreteSAC(obs_dim=2, n_actions=2, cfg=cfg)
    _constant_net(sac.actor, [math.log(0.25), math.log(0.75)])
    _constant_net(sac.q1_target, [1.0, 2.0])
    _constant_net(sac.q2_target, [3.0, 0.0])
    _constant_net(sac.q1, [0.0, 10.0])
    _constant_net(sac.q2, [1.0, 20.0])
    batch = {
        "obs": torch.zeros(2, 2), "next_obs": torch.zeros(2, 2),
        "action": torch.tensor([0, 1]), "reward": torch.tensor([0.5, 0.5]),
        "done": torch.tensor([False, True]),
        "mask": torch.ones(2, 2, dtype=torch.bool),
        "next_mask": torch.tensor([[True, True], [False, False]]),  # terminal row may have no legal action
    }
    loss, q_min = sac.critic_loss(batch)
    y = torch.tensor([2.0 * 0.5 + 0.5 * V_NEXT, 1.0])
    q1 = torch.tensor([0.0, 10.0])
    q2 = torch.tensor([1.0, 20.0])
    expected = ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean()
    assert loss.item() == pytest.approx(expected.item(), rel=1e-5)
    assert torch.allclose(q_min, torch.tensor([[0.0, 10.0]] * 2))


def test_actor_loss_known_case():
    p = torch.tensor([[0.25, 0.75]])
    loss = actor_loss_fn(p, p.log(), torch.tensor([[1.0, 0.0]]), alpha=0.5)
    # sum_a pi (alpha log pi - q) = -V_NEXT for the same numbers
    assert loss.item() == pytest.approx(-V_NEXT, abs=1e-6)


def test_actor_loss_ignores_illegal_q_and_pushes_towards_best_legal_action():
    logits = torch.zeros(1, 3, requires_grad=True)
    mask = torch.tensor([[True, True, False]])
    probs, log_probs = masked_log_softmax(logits, mask)
    loss = actor_loss_fn(probs, log_probs, torch.tensor([[0.0, 1.0, 1e9]]), alpha=0.1)
    assert torch.isfinite(loss)
    loss.backward()
    assert logits.grad[0, 1] < 0 < logits.grad[0, 0]  # descent raises the better legal action
    assert logits.grad[0, 2] == 0


@pytest.mark.parametrize("logits, expect_decrease", [([0.0, 0.0, 0.0, 0.0], True), ([10.0, 0.0, 0.0, 0.0], False)])
def test_temperature_gradient_direction(logits, expect_decrease):
    cfg = PearlConfig(architecture="mlp", hidden_sizes=(4,), latent_dim=0, target_entropy_ratio=0.6, alpha_lr=0.1, initial_alpha=1.0)
    sac = DiscreteSAC(obs_dim=2, n_actions=4, cfg=cfg)
    _constant_net(sac.actor, logits)
    batch = {"obs": torch.zeros(8, 2), "mask": torch.ones(8, 4, dtype=torch.bool)}
    _, t_loss, ent = sac.actor_and_temperature_loss(batch, q_min=torch.zeros(8, 4))
    before = sac.alpha.item()
    sac.alpha_opt.zero_grad()
    t_loss.backward()
    # gradient in log(alpha) is H - H_target
    assert sac.log_alpha.grad.item() == pytest.approx(ent.mean().item() - 0.6 * math.log(4), abs=1e-5)
    sac.alpha_opt.step()
    assert (sac.alpha.item() < before) == expect_decrease


def test_single_legal_action_states_do_not_move_temperature():
    cfg = PearlConfig(architecture="mlp", hidden_sizes=(4,), latent_dim=0)
    sac = DiscreteSAC(obs_dim=2, n_actions=3, cfg=cfg)
    mask = torch.tensor([[True, False, False]] * 4)
    _, t_loss, _ = sac.actor_and_temperature_loss({"obs": torch.zeros(4, 2), "mask": mask}, torch.zeros(4, 3))
    t_loss.backward()
    assert sac.log_alpha.grad.item() == 0.0


def test_polyak_update_arithmetic():
    src, tgt = nn.Linear(2, 2), nn.Linear(2, 2)
    with torch.no_grad():
        for p in src.parameters():
            p.fill_(1.0)
        for p in tgt.parameters():
            p.fill_(0.0)
    polyak_update(tgt, src, tau=0.1)
    assert all(torch.allclose(p, torch.full_like(p, 0.1)) for p in tgt.parameters())
    polyak_update(tgt, src, tau=0.1)
    assert all(torch.allclose(p, torch.full_like(p, 0.19)) for p in tgt.parameters())


def test_update_moves_targets_by_tau_and_keeps_them_frozen():
    cfg = PearlConfig(architecture="mlp", hidden_sizes=(8,), latent_dim=0, tau=0.5)
    sac = DiscreteSAC(obs_dim=2, n_actions=2, cfg=cfg)
    old_t = [p.clone() for p in sac.q1_target.parameters()]
    batch = {"obs": torch.randn(16, 2), "next_obs": torch.randn(16, 2), "action": torch.randint(0, 2, (16,)),
             "reward": torch.randn(16), "done": torch.zeros(16, dtype=torch.bool),
             "mask": torch.ones(16, 2, dtype=torch.bool), "next_mask": torch.ones(16, 2, dtype=torch.bool)}
    stats = sac.update(batch)
    assert all(torch.isfinite(v) for v in stats.values())
    for old, new, src in zip(old_t, sac.q1_target.parameters(), sac.q1.parameters()):
        assert torch.allclose(new, 0.5 * old + 0.5 * src.detach())
        assert not new.requires_grad


# ----------------------------------------------------------------------------------------------
# learning: multi-task SAC (latent_dim = 0) on a tiny masked fake batched environment
# ----------------------------------------------------------------------------------------------


class MaskedChainEnv:
    """Batched fake: obs (t/H, parity); action 2 pays 1 but is illegal on odd steps, action 1 pays
    0.5, actions 0 and 3 pay 0. Optimal return over H=6: 4.5; uniform-random over legal: 1.625.
    Choosing an illegal action raises, so a mask bug fails the test."""

    def __init__(self, tasks, seed, horizon=6):
        self.tasks, self.n, self.obs_dim, self.n_actions = list(tasks), len(tasks), 2, 4
        self.max_horizon = horizon
        self.t, self.ended = 0, np.ones(self.n, bool)

    def set_tasks(self, tasks):
        assert len(tasks) == self.n
        self.tasks = list(tasks)

    def _obs_mask(self):
        obs = np.stack([np.full(self.n, self.t / self.max_horizon), np.full(self.n, self.t % 2)], 1)
        mask = np.ones((self.n, 4), bool)
        mask[:, 2] = self.t % 2 == 0
        return obs.astype(np.float32), mask

    def reset(self, seed=None):
        self.t, self.ended = 0, np.zeros(self.n, bool)
        return self._obs_mask()

    def step(self, actions):
        actions = np.asarray(actions)
        _, mask = self._obs_mask()
        live = ~self.ended
        if not mask[live, actions[live]].all():
            raise ValueError(f"illegal action {actions} at t={self.t}")
        reward = np.select([actions == 2, actions == 1], [1.0, 0.5], 0.0).astype(np.float32) * live
        self.t += 1
        self.ended |= self.t >= self.max_horizon
        obs, mask = self._obs_mask()
        return obs, reward, np.zeros(self.n, bool), self.ended.copy(), mask


def test_discrete_sac_learns_masked_chain():
    torch.manual_seed(0)
    cfg = PearlConfig(
        seed=0, architecture="mlp", latent_dim=0, hidden_sizes=(32, 32), gamma=0.9, actor_lr=3e-3, critic_lr=3e-3, alpha_lr=3e-3,
        meta_batch_size=2, batch_size=64, num_tasks_per_collect=2, num_initial_episodes=2,
        num_episodes_prior=2, num_extra_rl_episodes_posterior=0, num_grad_steps_per_iteration=50,
        replay_capacity_per_task=2000,
    )
    trainer = PearlTrainer(cfg, ["a", "b"], env_factory=lambda tasks, seed: MaskedChainEnv(tasks, seed))
    random_return = 3 * (1.5 / 4) + 3 * (0.5 / 3)  # 1.625
    for _ in range(20):
        stats = trainer.train_iteration()
    assert math.isfinite(stats["critic_loss"]) and stats["alpha"] > 0
    greedy = trainer.meta_test(["a", "b"], n_context_episodes=0, n_eval_rollouts=2, temperature=0.0)
    sampled = trainer.meta_test(["a", "b"], n_context_episodes=0, n_eval_rollouts=5, temperature=1.0)
    assert greedy.shape == (2, 1)
    assert greedy.mean() >= 4.0, greedy  # optimum 4.5
    assert sampled.mean() > random_return + 1.0, sampled


def test_structured_agent_keeps_its_checkpoint_keys_and_reloads_the_same_q_values():
    """Checkpoints name the networks actor, q1, q2, q1_target, q2_target (pearl.pt files written before
    the fused color layers load as they are): a state dict moved to a fresh agent gives the same Q values."""
    cfg = PearlConfig(architecture="color_equivariant", hidden_sizes=(16,), film=True, slot_latent_dim=2)
    from hhrc_suite.tasks import observation as ob

    torch.manual_seed(0)
    a = DiscreteSAC(ob.OBS_DIM, ob.MAX_COLORS + 1, cfg)
    torch.manual_seed(1)
    b = DiscreteSAC(ob.OBS_DIM, ob.MAX_COLORS + 1, cfg)
    state = a.state_dict()
    assert {k.split(".")[0] for k in state} == {"actor", "q1", "q2", "q1_target", "q2_target", "log_alpha"}
    b.load_state_dict(state)
    obs = torch.rand(3, 5, ob.OBS_DIM)
    z = torch.randn(3, cfg.z_dim)
    with torch.no_grad():
        for net in ("q1", "q2", "q1_target", "actor"):
            torch.testing.assert_close(b.evaluate(getattr(b, net), obs, z), a.evaluate(getattr(a, net), obs, z),
                                       rtol=0, atol=0)
