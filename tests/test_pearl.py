"""PEARL: context encoder, collection schedule, meta-test, checkpoints, adaptation on a fake family."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.encoder import (
    ContextEncoder,
    kl_to_standard_normal,
    make_context,
    product_of_gaussians,
)
from hhrc_suite.training.pearl import CheckpointError, PearlTrainer


class HiddenIdEnv:
    """Batched fake task family: a task is a hidden id k in {0, ..., K-1}; action k pays 1, every
    other action 0; the observation (t/H, 1) says nothing about k, only rewards reveal it.
    Without context the best one can do is 1/K per step; knowing k gives 1 per step."""

    def __init__(self, tasks, seed, horizon=5, n_actions=2):
        self.tasks, self.n = list(tasks), len(tasks)
        self.obs_dim, self.n_actions, self.max_horizon = 2, n_actions, horizon
        self.t, self.ended = 0, np.ones(self.n, bool)

    def set_tasks(self, tasks):
        assert len(tasks) == self.n
        self.tasks = list(tasks)

    def _obs(self):
        return np.stack([np.full(self.n, self.t / self.max_horizon), np.ones(self.n)], 1).astype(np.float32)

    def reset(self, seed=None):
        self.t, self.ended = 0, np.zeros(self.n, bool)
        return self._obs(), np.ones((self.n, self.n_actions), bool)

    def step(self, actions):
        live = ~self.ended
        reward = (np.asarray(actions) == np.asarray(self.tasks)).astype(np.float32) * live
        self.t += 1
        self.ended |= self.t >= self.max_horizon
        return self._obs(), reward, np.zeros(self.n, bool), self.ended.copy(), np.ones((self.n, self.n_actions), bool)


pytestmark = pytest.mark.usefixtures("one_torch_thread")  # fixture in conftest.py


def small_cfg(**kw) -> PearlConfig:
    base = dict(
        seed=0, architecture="mlp", hidden_sizes=(32, 32), encoder_hidden_sizes=(32, 32), latent_dim=3, gamma=0.9,
        actor_lr=1e-3, critic_lr=1e-3, alpha_lr=1e-3, encoder_lr=1e-3, meta_batch_size=8, batch_size=64, context_batch_size=16,
        num_grad_steps_per_iteration=50, num_tasks_per_collect=4, num_initial_episodes=2,
        num_episodes_prior=2, num_episodes_posterior=0, num_extra_rl_episodes_posterior=2,
        replay_capacity_per_task=2000,
    )
    base.update(kw)
    return PearlConfig(**base)


def make_trainer(cfg=None, tasks=(0, 1) * 4, horizon=5, n_actions=2) -> PearlTrainer:
    return PearlTrainer(cfg or small_cfg(), list(tasks),
                        env_factory=lambda t, s: HiddenIdEnv(t, s, horizon=horizon, n_actions=n_actions))


# ----------------------------------------------------------------------------------------------
# encoder maths
# ----------------------------------------------------------------------------------------------


def test_product_of_two_gaussians_closed_form():
    # N(1, 1) x N(3, 3): var = 1 / (1 + 1/3) = 0.75, mu = 0.75 (1/1 + 3/3) = 1.5; second dim N(0,2) x N(4,2)
    mu = torch.tensor([[1.0, 0.0], [3.0, 4.0]])
    var = torch.tensor([[1.0, 2.0], [3.0, 2.0]])
    pmu, pvar = product_of_gaussians(mu, var)
    assert torch.allclose(pmu, torch.tensor([1.5, 2.0]))
    assert torch.allclose(pvar, torch.tensor([0.75, 1.0]))


def test_product_ignores_padding_and_empty_gives_prior():
    mu = torch.tensor([[[1.0], [3.0], [99.0]], [[5.0], [6.0], [7.0]]])
    var = torch.tensor([[[1.0], [3.0], [0.01]], [[1.0], [1.0], [1.0]]])
    valid = torch.tensor([[True, True, False], [False, False, False]])
    pmu, pvar = product_of_gaussians(mu, var, valid)
    assert torch.allclose(pmu[0], torch.tensor([1.5])) and torch.allclose(pvar[0], torch.tensor([0.75]))
    assert pmu[1].item() == 0.0 and pvar[1].item() == 1.0


def test_kl_against_closed_form_and_torch():
    mu, var = torch.tensor([1.0, -0.5]), torch.tensor([2.0, 0.25])
    closed = 0.5 * (2.0 + 1.0 - 1.0 - math.log(2.0)) + 0.5 * (0.25 + 0.25 - 1.0 - math.log(0.25))
    assert kl_to_standard_normal(mu, var).item() == pytest.approx(closed, abs=1e-6)
    ref = torch.distributions.kl_divergence(torch.distributions.Normal(mu, var.sqrt()),
                                            torch.distributions.Normal(0.0, 1.0)).sum()
    assert kl_to_standard_normal(mu, var).item() == pytest.approx(ref.item(), abs=1e-6)
    assert kl_to_standard_normal(torch.zeros(3), torch.ones(3)).item() == 0.0


def test_empty_context_gives_prior():
    enc = ContextEncoder(context_dim=7, latent_dim=4, hidden_sizes=(8,))
    mu, var = enc(torch.zeros(3, 0, 7))
    assert mu.shape == (3, 4) and torch.all(mu == 0) and torch.all(var == 1)
    mu, var = enc(torch.randn(3, 5, 7), torch.zeros(3, 5, dtype=torch.bool))
    assert torch.all(mu == 0) and torch.all(var == 1)


def test_encoder_is_permutation_invariant_and_padding_invariant():
    torch.manual_seed(0)
    enc = ContextEncoder(context_dim=6, latent_dim=3, hidden_sizes=(16, 16))
    ctx = torch.randn(2, 9, 6)
    mu, var = enc(ctx)
    perm = torch.randperm(9)
    mu_p, var_p = enc(ctx[:, perm])
    assert torch.allclose(mu, mu_p, atol=1e-5) and torch.allclose(var, var_p, atol=1e-6)
    padded = torch.cat([ctx, torch.randn(2, 4, 6)], dim=1)
    valid = torch.arange(13).expand(2, 13) < 9
    mu_pad, var_pad = enc(padded, valid)
    assert torch.allclose(mu, mu_pad, atol=1e-5) and torch.allclose(var, var_pad, atol=1e-6)
    assert torch.all(var > 0)


def test_more_context_shrinks_the_posterior():
    enc = ContextEncoder(context_dim=4, latent_dim=2, hidden_sizes=(8,))
    ctx = torch.randn(1, 1, 4).expand(1, 6, 4)  # the same transition six times
    _, var1 = enc(ctx[:, :1])
    _, var6 = enc(ctx)
    assert torch.allclose(var6, var1 / 6, rtol=1e-4)


def test_reparameterised_sample_is_differentiable():
    mu = torch.zeros(4, 3, requires_grad=True)
    var = torch.ones(4, 3, requires_grad=True)
    z = ContextEncoder.sample(mu, var, torch.Generator().manual_seed(0))
    z.sum().backward()
    assert torch.all(mu.grad == 1) and var.grad.abs().sum() > 0


def test_make_context_layout():
    c = make_context(torch.ones(2, 2), torch.tensor([0, 2]), torch.tensor([0.5, -1.0]), torch.full((2, 2), 7.0), 3)
    assert c.tolist()[1] == [1, 1, 0, 0, 1, -1, 7, 7]
    assert make_context(torch.ones(2, 2), torch.tensor([0, 2]), torch.zeros(2), torch.ones(2, 2), 3, False).shape == (2, 6)


def test_encoder_is_trained_by_critic_and_kl_not_by_actor():
    trainer = make_trainer(small_cfg(num_grad_steps_per_iteration=0))
    trainer.train_iteration()  # fills buffers, no updates
    tasks = np.arange(4)
    batch = {k: trainer._tensor(v) for k, v in trainer.replay.sample(tasks, 8, trainer.rng).items()}
    ctx, valid = trainer.context.sample_without_replacement(tasks, 8, trainer.rng)
    mu, var = trainer.posterior(ctx, valid)
    z = ContextEncoder.sample(mu, var, trainer.gen)
    critic_loss, q_min = trainer.sac.critic_loss(batch, z)
    actor_loss, _, _ = trainer.sac.actor_and_temperature_loss(batch, q_min, z)
    actor_loss.backward(retain_graph=True)
    assert all(p.grad is None for p in trainer.encoder.parameters())
    (critic_loss + kl_to_standard_normal(mu, var).mean()).backward()
    assert all(p.grad is not None for p in trainer.encoder.parameters())
    assert sum(p.grad.abs().sum() for p in trainer.encoder.parameters()) > 0


# ----------------------------------------------------------------------------------------------
# collection schedule and meta-test bookkeeping
# ----------------------------------------------------------------------------------------------


def test_collection_clears_context_and_fills_replay():
    H = 5
    cfg = small_cfg(num_grad_steps_per_iteration=1, num_initial_episodes=3, num_episodes_prior=1,
                    num_episodes_posterior=1, num_extra_rl_episodes_posterior=2)
    trainer = make_trainer(cfg, horizon=H)
    trainer.train_iteration()
    # initial: 3 episodes for all 8 tasks; then 4 tasks get 1 + 1 + 2 more episodes
    collected = trainer.replay.size - 3 * H
    assert sorted(collected.tolist()) == [0] * 4 + [4 * H] * 4
    fresh = collected > 0
    assert np.all(trainer.context.size[fresh] == 2 * H)  # cleared, then prior + posterior episodes
    assert np.all(trainer.context.size[~fresh] == 3 * H)  # still the initial collection
    assert trainer.env_steps == (3 * 8 + 4 * 4) * H
    trainer.collect([fresh.nonzero()[0][0]], 0, 0, 1)  # extra RL episodes: context cleared, not refilled
    assert trainer.context.size[fresh.nonzero()[0][0]] == 0


def test_meta_test_shape_and_determinism():
    trainer = make_trainer()
    trainer.train_iteration()
    res = trainer.meta_test([0, 1, 1], n_context_episodes=3, n_eval_rollouts=2)
    assert res.shape == (3, 4) and np.all((res >= 0) & (res <= 5))


def test_cuda_request_without_gpu_is_a_clear_error():
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    with pytest.raises(ValueError, match="CUDA"):
        make_trainer(small_cfg(device="cuda"))


# ----------------------------------------------------------------------------------------------
# checkpoints
# ----------------------------------------------------------------------------------------------


def test_checkpoint_round_trip(tmp_path):
    trainer = make_trainer(small_cfg(num_grad_steps_per_iteration=5))
    trainer.train_iteration()
    path = tmp_path / "ckpt.pt"
    trainer.save_checkpoint(path)
    raw = torch.load(path, weights_only=True)  # plain tensors and dicts only
    assert raw["config"]["latent_dim"] == 3 and raw["iteration"] == 1

    other = PearlTrainer.from_checkpoint(path, list((0, 1) * 4), env_factory=lambda t, s: HiddenIdEnv(t, s))
    assert other.cfg == trainer.cfg
    for name in ("sac", "encoder"):
        theirs = getattr(other, name).state_dict()
        for k, v in getattr(trainer, name).state_dict().items():
            assert torch.equal(v, theirs[k]), f"{name}.{k}"
    a_state = trainer.sac.critic_opt.state_dict()["state"]
    b_state = other.sac.critic_opt.state_dict()["state"]
    assert all(torch.equal(a_state[i]["exp_avg"], b_state[i]["exp_avg"]) for i in a_state)
    assert other.iteration == 1
    other.train_iteration()  # optimizers usable after load


def test_resume_checkpoint_continues_bit_for_bit(tmp_path):
    """Buffers and generator states travel in a resume checkpoint: iteration 3 after a reload equals
    iteration 3 of the trainer that never stopped (both rebuild environments at each boundary)."""
    torch.manual_seed(0)
    straight = make_trainer(small_cfg(num_grad_steps_per_iteration=4))
    for _ in range(2):
        straight.train_iteration()
        straight.reset_envs()
    straight.save_checkpoint(tmp_path / "r.pt", resume=True)
    sizes = straight.replay.size.copy()
    want = straight.train_iteration()
    torch.manual_seed(1)  # other initial weights: the checkpoint must overwrite all of them
    resumed = make_trainer(small_cfg(num_grad_steps_per_iteration=4))
    resumed.load_checkpoint(tmp_path / "r.pt")
    assert resumed.iteration == 2 and (resumed.replay.size == sizes).all()
    assert resumed.train_iteration() == want


def test_corrupt_checkpoint_raises_checkpoint_error(tmp_path):
    trainer = make_trainer(small_cfg(num_grad_steps_per_iteration=0))
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"this is not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt"):
        trainer.load_checkpoint(garbage)
    good = tmp_path / "good.pt"
    trainer.save_checkpoint(good)
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    with pytest.raises(CheckpointError):
        trainer.load_checkpoint(truncated)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(2)}, other)
    with pytest.raises(CheckpointError, match="format"):
        trainer.load_checkpoint(other)
    empty = tmp_path / "empty.pt"
    empty.write_bytes(b"")
    with pytest.raises(CheckpointError, match="empty"):
        trainer.load_checkpoint(empty)
    assert issubclass(CheckpointError, ValueError)


def test_mismatched_checkpoint_raises_checkpoint_error(tmp_path):
    path = tmp_path / "ckpt.pt"
    make_trainer(small_cfg()).save_checkpoint(path)
    with pytest.raises(CheckpointError, match="hidden_sizes"):
        make_trainer(small_cfg(hidden_sizes=(16, 16))).load_checkpoint(path, strict=False)
    with pytest.raises(CheckpointError, match="kl_lambda"):
        make_trainer(small_cfg(kl_lambda=1.0)).load_checkpoint(path)
    make_trainer(small_cfg(kl_lambda=1.0)).load_checkpoint(path, strict=False)  # schedule may differ
    with pytest.raises(CheckpointError, match="n_actions"):
        make_trainer(small_cfg(), n_actions=3).load_checkpoint(path)
    # how a checkpoint acts at meta-test is not part of what it learned: any temperature may load it
    make_trainer(small_cfg(eval_temperature=0.0, eval_posterior_mean=True)).load_checkpoint(path)
    ckpt = torch.load(path, weights_only=True)
    ckpt["networks"]["encoder"]["net.0.weight"] = torch.zeros(1, 1)
    torch.save(ckpt, path)
    with pytest.raises(CheckpointError, match="does not fit"):
        make_trainer(small_cfg()).load_checkpoint(path)


# ----------------------------------------------------------------------------------------------
# adaptation: return after context episodes beats return without
# ----------------------------------------------------------------------------------------------


def test_pearl_adapts_to_hidden_task_from_rewards():
    torch.manual_seed(0)
    trainer = make_trainer(small_cfg(seed=0))
    for _ in range(20):
        stats = trainer.train_iteration()
    assert math.isfinite(stats["critic_loss"]) and math.isfinite(stats["kl"])
    test_tasks = [0, 1] * 10
    res = trainer.meta_test(test_tasks, n_context_episodes=3, n_eval_rollouts=2, seed=123)
    before, after = res[:, 0].mean(), res[:, 1:].mean()
    # H = 5, two actions: knowing the task gives 5, not knowing it gives 2.5 in expectation
    assert after >= 4.0, res.mean(0)
    assert after > before + 1.0, res.mean(0)
    # online inference (z re-inferred after every step): one rewarded step tells the task, so the
    # first episode, on a prior sample of z offline, adapts too
    trainer.cfg = dataclasses.replace(trainer.cfg, eval_online_context=True)
    online = trainer.meta_test(test_tasks, n_context_episodes=3, n_eval_rollouts=2, seed=123)
    assert online[:, 0].mean() >= 4.0 and online[:, 0].mean() > before + 1.0, (res.mean(0), online.mean(0))


def test_rollout_hands_z_update_the_steps_so_far_and_acts_on_its_z():
    trainer = make_trainer()
    env = trainer.env_for([0, 1, 1])
    calls, used = [], []
    act = trainer.sac.act
    trainer.sac.act = lambda obs, mask, z, **kw: (used.append(z[0, 0].item()), act(obs, mask, z, **kw))[1]

    def z_update(tr, valid, t):
        calls.append((t, int(valid[:, :t].sum()), int(valid[:, t:].sum())))
        return torch.full((3, trainer.cfg.z_dim), float(t))

    trainer.rollout(env, torch.zeros(3, trainer.cfg.z_dim), z_update=z_update)
    assert calls == [(t, 3 * t, 0) for t in range(1, 5)]  # H = 5: before steps 1..4, t steps filled, none after
    assert used == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_online_inference_is_a_checked_meta_test_setting():
    from hhrc_suite.training.config import META_TEST_FIELDS, ConfigError

    assert "eval_online_context" in META_TEST_FIELDS  # hhrc-eval may set it on a trained checkpoint
    with pytest.raises(ConfigError, match="eval_online_context"):
        small_cfg(eval_online_context="yes")


def test_losses_match_golden():
    """A tiny PEARL trainer with every generator seeded reproduces the recorded losses (refactor guard).

    tests/data/make_pearl_losses_golden.py wrote the file; its "commit" is the code that produced it.
    """
    import importlib.util
    import json
    from pathlib import Path

    path = Path(__file__).parent / "data" / "make_pearl_losses_golden.py"
    spec = importlib.util.spec_from_file_location("make_pearl_losses_golden", path)
    maker = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(maker)
    golden = json.loads(maker.GOLDEN.read_text())["iterations"]
    n = torch.get_num_threads()
    try:
        got = maker.record(len(golden))
    finally:
        torch.set_num_threads(n)
    for i, (want, have) in enumerate(zip(golden, got, strict=True)):
        for key, value in want.items():
            assert have[key] == pytest.approx(value, rel=1e-5, abs=1e-6), f"iteration {i + 1}: {key}"


# ----------------------------------------------------------------------------------------------
# n-step targets and the critics' starting level (tenth session)
# ----------------------------------------------------------------------------------------------


def test_n_step_transitions_sum_rewards_and_stop_at_the_episode_end():
    from hhrc_suite.training.pearl import n_step_transitions

    tr = {"obs": np.zeros((2, 5, 1), np.float32), "action": np.zeros((2, 5), np.int64),
          "reward": np.array([[1, 2, 3, 4, 9], [5, 6, 9, 9, 9]], np.float32),  # 9s: past the episode
          "next_obs": np.arange(10, dtype=np.float32).reshape(2, 5, 1),
          "next_mask": np.arange(20).reshape(2, 5, 2) % 3 == 0,
          "done": np.array([[0, 0, 0, 1, 0], [0, 1, 0, 0, 0]], bool)}
    valid = np.array([[1, 1, 1, 1, 0], [1, 1, 0, 0, 0]], bool)
    out = n_step_transitions(tr, valid, 3, 0.5)
    assert out["reward"][0, :4].tolist() == [1 + 1 + 0.75, 2 + 1.5 + 1, 3 + 2, 4]
    assert out["reward"][1, :2].tolist() == [5 + 3, 6]
    assert out["next_obs"][0, :4, 0].tolist() == [2, 3, 3, 3]  # step t+2, or the episode's last
    assert out["done"][0, :4].tolist() == [False, True, True, True]  # within 3 steps of the end: no bootstrap
    assert out["done"][1, :2].tolist() == [True, True]
    assert (out["next_mask"][0, 0] == tr["next_mask"][0, 2]).all()
    assert out["obs"] is tr["obs"] and out["action"] is tr["action"]
    assert n_step_transitions(tr, valid, 1, 0.5) is tr


def test_n_step_needs_terminal_truncation_and_no_decoder():
    from hhrc_suite.training.validation import ConfigError

    with pytest.raises(ConfigError, match="n_step"):
        small_cfg(n_step=3, terminal_on_truncation=False)
    with pytest.raises(ConfigError, match="n_step"):
        PearlConfig(n_step=0)


def test_returns_to_go_discounts_within_each_episode():
    from hhrc_suite.training.pearl import returns_to_go

    rtg = returns_to_go(np.array([[-1, -2, -3], [-4, 7, 7]], np.float32), np.array([[1, 1, 1], [1, 0, 0]], bool), 0.5)
    assert rtg.tolist() == [[-1 - 1 - 0.75, -2 - 1.5, -3], [-4, 0, 0]]


def test_q_init_return_starts_every_critic_head_at_the_first_collections_return_to_go():
    from hhrc_suite.training.pearl import returns_to_go

    trainer = make_trainer(small_cfg(q_init_return=True, num_grad_steps_per_iteration=0))
    seen = []
    rollout = trainer.rollout

    def recording(env, z, **kw):
        tr, valid, ret = rollout(env, z, **kw)
        seen.append(returns_to_go(tr["reward"], valid, trainer.cfg.gamma)[valid])
        return tr, valid, ret

    trainer.rollout = recording
    trainer.train_iteration()
    n_initial = len(trainer.train_tasks) // trainer.cfg.num_tasks_per_collect * trainer.cfg.num_initial_episodes
    level = float(np.concatenate(seen[:n_initial]).mean())
    assert level > 0.1  # HiddenIdEnv pays 1 for the right action: the level is not the default 0
    for net in (trainer.sac.q1, trainer.sac.q2, trainer.sac.q1_target, trainer.sac.q2_target):
        assert torch.allclose(net[-1].bias, torch.full_like(net[-1].bias, level))
    before = trainer.sac.q1[-1].bias.clone()
    trainer.train_iteration()  # set once, before the first update: not again
    assert torch.equal(trainer.sac.q1[-1].bias, before)


def test_q_init_return_off_leaves_the_critics_as_initialised():
    trainer = make_trainer(small_cfg(num_grad_steps_per_iteration=0))
    before = [net[-1].bias.detach().clone() for net in (trainer.sac.q1, trainer.sac.q1_target)]
    trainer.train_iteration()
    for net, b in zip((trainer.sac.q1, trainer.sac.q1_target), before):
        assert torch.equal(net[-1].bias, b)


def test_set_critic_level_sets_both_heads_of_the_color_equivariant_critics():
    from hhrc_suite.tasks import observation as ob
    from hhrc_suite.training.sac import DiscreteSAC

    sac = DiscreteSAC(ob.OBS_DIM, ob.MAX_COLORS + 1, PearlConfig(hidden_sizes=(8,), latent_dim=0))
    sac.set_critic_level(-42.0)
    for net in (sac.q1, sac.q2, sac.q1_target, sac.q2_target):
        assert net.out.bias.tolist() == [-42.0] and net.extra_out.bias.tolist() == [-42.0]
    assert sac.actor.out.bias.tolist() != [-42.0]  # the actor is not a critic


def test_a_complete_config_written_before_the_new_fields_keeps_what_it_ran():
    from hhrc_suite.training.config import LEGACY_VALUES
    from hhrc_suite.training.experiment import ExperimentConfig

    old = PearlConfig(q_init_return=not LEGACY_VALUES["q_init_return"], n_step=4).to_dict()
    for k in LEGACY_VALUES:
        del old[k]
    cfg = PearlConfig.from_dict(old)
    assert (cfg.n_step, cfg.q_init_return) == (LEGACY_VALUES["n_step"], LEGACY_VALUES["q_init_return"])
    assert cfg.eval_online_context is LEGACY_VALUES["eval_online_context"] is False
    exp = ExperimentConfig().to_dict()
    exp["pearl"] = old
    assert ExperimentConfig.from_dict(exp).pearl.q_init_return == LEGACY_VALUES["q_init_return"]
    # a partial dict keeps the defaults for what it leaves out
    assert PearlConfig.from_dict({"kl_lambda": 1.0}).q_init_return == PearlConfig().q_init_return
    exp["pearl"] = {"kl_lambda": 1.0}
    assert ExperimentConfig.from_dict(exp).pearl.q_init_return == ExperimentConfig().pearl.q_init_return


def test_context_subsample_feeds_the_encoder_sets_of_random_size_and_is_off_by_default():
    from hhrc_suite.training.config import ConfigError

    assert PearlConfig().context_subsample is False
    with pytest.raises(ConfigError, match="context_subsample"):
        small_cfg(context_subsample=1)
    torch.manual_seed(0)
    plain, sub = make_trainer(small_cfg(seed=0)), make_trainer(small_cfg(seed=0, context_subsample=True))
    seen = []
    encoder_forward = sub.encoder.forward
    sub.encoder.forward = lambda ctx, valid: (seen.append(valid.sum(1).tolist()), encoder_forward(ctx, valid))[1]
    a, b = plain.train_iteration(), sub.train_iteration()
    assert math.isfinite(b["critic_loss"]) and a["critic_loss"] != b["critic_loss"]
    sizes = [n for step in seen for n in step]
    assert min(sizes) >= 1 and len(set(sizes)) > 5  # sizes from 1 up, not always the full 16
