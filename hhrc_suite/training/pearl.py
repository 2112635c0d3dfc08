"""PEARL (Rakelly et al. 2019) on discrete soft actor-critic, over a batched environment.

One iteration of meta-training (``PearlTrainer.train_iteration``):

1. (first iteration) every training task without data: ``num_initial_episodes`` episodes, z ~ prior.
2. Sample ``num_tasks_per_collect`` training tasks; clear their context buffers; roll them out in
   lockstep through one batched environment:
   ``num_episodes_prior`` episodes with z ~ N(0, I)            -> replay + context buffer,
   ``num_episodes_posterior`` with z ~ q(z | context so far)   -> replay + context buffer,
   ``num_extra_rl_episodes_posterior`` with z ~ q(z | context) -> replay only.
   z is drawn once per episode (PEARL's posterior sampling).
3. ``num_grad_steps_per_iteration`` gradient steps, each on a meta-batch of tasks at once:
   context c ~ context buffer, z ~ q(z | c) (reparameterised), RL batch ~ replay buffer;
   critic loss(z) + kl_lambda * KL(q(z|c) || N(0, I)) trains critics and encoder; the actor and
   the temperature see z detached.

Meta-test (``PearlTrainer.meta_test``): empty context -> episode with z ~ prior -> add it to the
context -> z ~ posterior -> episode ... returns the return after 0, 1, ..., k context episodes.

``slot_latent_dim > 0`` adds a slot-structured part to z (``encoder.SlotFactors``: per sub-goal slot,
factors from that slot's view of each transition; ``networks.SlotAttention`` reads it in the actor
and critics). z stays one flat vector [flat part, slot 0, ..., slot S-1] everywhere in this file.

``latent_dim = 0`` turns the encoder off (z = None): the same loop is then multi-task discrete
SAC, the non-adaptive baseline.

The environment is duck-typed (``hhrc_suite.environments.batched.BatchedBuildEnv``)::

    env = factory(tasks, seed); env.n, env.obs_dim, env.n_actions, env.max_horizon
    env.set_tasks(tasks); obs, mask = env.reset(seed=None)
    obs, reward, terminated, truncated, mask = env.step(actions)   # no auto-reset
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

from hhrc_suite.training.buffers import MultiTaskBuffer, random_prefix, with_episode_so_far
from hhrc_suite.training import checkpoint, cpu_memory
from hhrc_suite.training.checkpoint import ARCHITECTURE_FIELDS, CHECKPOINT_FORMAT, CheckpointError
from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.encoder import (
    ContextEncoder,
    SlotDecoder,
    SlotFactors,
    context_dim,
    kl_to_standard_normal,
    make_context,
    privileged_z,
)
from hhrc_suite.training.sac import DiscreteSAC

__all__ = ["ARCHITECTURE_FIELDS", "CHECKPOINT_FORMAT", "CheckpointError", "IterationAborted", "PearlTrainer",
           "default_env_factory"]  # the checkpoint names stay importable from here


def n_step_transitions(tr: dict, valid: np.ndarray, n: int, gamma: float) -> dict:
    """Rollout arrays (slots, H, ...) as n-step transitions: reward = sum_{j<m} gamma^j r_{t+j}, next_obs,
    next_mask and done those of step t+m-1, where m = min(n, steps left in the episode). The critic then
    bootstraps with gamma^n (``DiscreteSAC.critic_loss``): an episode that ends within n steps is done there
    (``terminal_on_truncation``), so m < n never bootstraps. n = 1 returns ``tr`` itself."""
    if n <= 1:
        return tr
    slots, H = valid.shape
    length = valid.sum(axis=1)  # rollouts fill steps 0..length-1 of each slot
    t = np.arange(H)
    last = np.minimum(t[None, :] + n - 1, np.maximum(length[:, None] - 1, 0))  # (slots, H)
    rewards = np.where(valid, tr["reward"], 0.0).astype(np.float64)
    padded = np.concatenate([rewards, np.zeros((slots, n - 1))], axis=1)
    nstep = sum(gamma ** j * padded[:, j:j + H] for j in range(n))
    rows = np.arange(slots)[:, None]
    out = dict(tr)
    out["reward"] = nstep.astype(np.float32)
    for k in ("next_obs", "next_mask", "done"):
        out[k] = tr[k][rows, last]
    return out


def returns_to_go(reward: np.ndarray, valid: np.ndarray, gamma: float) -> np.ndarray:
    """(slots, H): sum_{j >= t} gamma^(j - t) r_j over each slot's valid steps (0 past them)."""
    r = np.where(valid, reward, 0.0).astype(np.float64)
    out = np.zeros_like(r)
    acc = np.zeros(r.shape[0])
    for t in range(r.shape[1] - 1, -1, -1):
        acc = r[:, t] + gamma * acc
        out[:, t] = acc
    return out


class IterationAborted(Exception):
    """``train_iteration(stop=...)`` was told to stop; the trainer is mid-iteration and must be discarded."""


def default_env_factory(tasks: Sequence[Any], seed: int):
    from hhrc_suite.environments.batched import BatchedBuildEnv  # imported late: training is a leaf

    return BatchedBuildEnv(list(tasks), seed=seed)


class PearlTrainer:
    def __init__(
        self,
        cfg: PearlConfig,
        train_tasks: Sequence[Any],
        env_factory: Callable[[Sequence[Any], int], Any] | None = None,
    ):
        if len(train_tasks) == 0:
            raise ValueError("PearlTrainer needs at least one training task")
        self.cfg = cfg
        self.train_tasks = list(train_tasks)
        self.env_factory = env_factory or default_env_factory
        if cfg.torch_num_threads > 0:
            torch.set_num_threads(cfg.torch_num_threads)
        if cfg.device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError(f"device {cfg.device!r} requested but torch sees no CUDA device")
        self.device = torch.device(cfg.device)
        if self.device.type == "cpu":
            cpu_memory.keep_freed_memory()  # a step's tensors reuse the heap instead of faulting pages in
        self.rng = np.random.default_rng(cfg.seed)
        self.gen = torch.Generator(device=self.device).manual_seed(cfg.seed)
        self._envs: dict[int, Any] = {}  # one batched env per batch size, re-tasked with set_tasks
        self.obs_dim: int | None = None
        self.n_actions: int | None = None

        n_collect = min(cfg.num_tasks_per_collect, len(self.train_tasks))
        env = self._env(self.train_tasks[:n_collect])
        self.obs_dim, self.n_actions = int(env.obs_dim), int(env.n_actions)
        # The longest episode over all training tasks (env.max_horizon is per task set) sizes the
        # context buffer.
        self.max_horizon = 0
        for start in range(0, len(self.train_tasks), n_collect):
            chunk = self.train_tasks[start:start + n_collect]
            self.max_horizon = max(self.max_horizon, int(self._env(chunk).max_horizon))

        self.sac = DiscreteSAC(self.obs_dim, self.n_actions, cfg)
        self.encoder: ContextEncoder | None = None
        self.encoder_opt: torch.optim.Optimizer | None = None
        # The diagnostic privileged latent: z is each task's true hidden parameters, no encoder.
        self.privileged = bool(cfg.privileged_latent and cfg.latent_dim > 0)
        if self.privileged:
            self._train_z = self.true_z(self.train_tasks)
        elif cfg.latent_dim > 0:
            cdim = context_dim(self.obs_dim, self.n_actions, cfg.use_next_obs_in_context)
            slots = None
            if cfg.slot_latent_dim > 0:
                # one small net applied per slot (4x the rows of the flat encoder): 64 wide is plenty for 15 inputs
                slots = SlotFactors(self.obs_dim, self.n_actions, cfg.slot_latent_dim, (64, 64))
            self.encoder = ContextEncoder(cdim, cfg.latent_dim, cfg.encoder_hidden_sizes, slots,
                                          infer_flat=cfg.infer_flat_latent).to(self.device)
            if cfg.decoder_lambda > 0:  # a submodule of the encoder: its optimizer and checkpoint hold it
                self.encoder.decoder = SlotDecoder(cfg.slot_latent_dim).to(self.device)
            self.encoder_opt = torch.optim.Adam(self.encoder.parameters(), lr=cfg.encoder_lr, foreach=True)

        n_train = len(self.train_tasks)
        self.replay = MultiTaskBuffer(n_train, cfg.replay_capacity_per_task, self.obs_dim, self.n_actions)
        context_episodes = max(cfg.num_initial_episodes, cfg.num_episodes_prior + cfg.num_episodes_posterior, 1)
        self.context = MultiTaskBuffer(n_train, context_episodes * self.max_horizon, self.obs_dim, self.n_actions)
        self.iteration = 0
        self.env_steps = 0
        self._returns_to_go: list[np.ndarray] | None = None  # collected only for pearl.q_init_return's first level

    # ------------------------------------------------------------------------------------------
    # environment and rollouts
    # ------------------------------------------------------------------------------------------

    def set_env_factory(self, env_factory: Callable[[Sequence[Any], int], Any]) -> None:
        """Roll out in environments from ``env_factory(tasks, seed)`` from now on (e.g. the physics body)."""
        self.env_factory = env_factory
        self.reset_envs()

    def reset_envs(self) -> None:
        """Drop the cached environments: the next rollout builds fresh ones, seeded from ``self.rng``.
        The experiment does this after every iteration so that a resumed run, which cannot restore an
        environment's generators, follows the same draws as an uninterrupted one."""
        self._envs.clear()

    def env_for(self, tasks: Sequence[Any]):
        """The (cached) batched environment set to ``tasks``: what ``meta_test(tasks)`` rolls out in."""
        return self._env(tasks)

    def _env(self, tasks: Sequence[Any]):
        n = len(tasks)
        if n not in self._envs:
            self._envs[n] = self.env_factory(list(tasks), int(self.rng.integers(2**31)))
        else:
            self._envs[n].set_tasks(list(tasks))
        env = self._envs[n]
        if env.n != n:
            raise ValueError(f"environment has {env.n} slots for {n} tasks")
        if self.obs_dim is not None and (env.obs_dim, env.n_actions) != (self.obs_dim, self.n_actions):
            raise ValueError(f"environment spaces (obs_dim={env.obs_dim}, n_actions={env.n_actions}) differ "
                             f"from the trainer's ({self.obs_dim}, {self.n_actions})")
        return env

    def true_z(self, tasks: Sequence[Any]) -> torch.Tensor:
        """(n, z_dim): the privileged latent of ``tasks`` (``encoder.privileged_z``)."""
        from hhrc_suite.tasks.spec import MAX_SUBGOALS

        return privileged_z(tasks, self.cfg.latent_dim, self.cfg.slot_latent_dim, MAX_SUBGOALS).to(self.device)

    def _privileged_z(self, train_ids=None, tasks: Sequence[Any] | None = None) -> torch.Tensor | None:
        """The diagnostic privileged latent (``cfg.privileged_latent``): the true z of the training tasks with ids
        ``train_ids`` (computed once) or of ``tasks`` (``true_z``, looked up on the instance:
        ``benchmarks/privileged_probe.py`` replaces it). None for a trainer that infers z (or has none): the
        caller then does."""
        if not self.privileged:
            return None
        return self._train_z[torch.as_tensor(train_ids)] if tasks is None else self.true_z(tasks)

    def _tensor(self, x: np.ndarray, dtype=None) -> torch.Tensor:
        return torch.as_tensor(x, dtype=dtype, device=self.device)

    @torch.no_grad()
    def rollout(self, env, z: torch.Tensor | None, temperature: float = 1.0, seed: int | None = None,
                z_update: Callable[[dict, np.ndarray, int], torch.Tensor] | None = None):
        """One episode in every slot of ``env`` with a fixed z per slot (n, L) or None.

        Actions are sampled at ``temperature`` (see ``DiscreteSAC.act``; 0 = argmax).
        ``z_update(transitions, valid, t)``, if given, replaces z before every step t >= 1, from the
        episode's first t steps (online inference, ``cfg.eval_online_context``).

        Returns ``(transitions, valid, returns)``: arrays (n, H, ...), bool (n, H) marking the
        steps taken before each slot's episode ended, and the undiscounted return per slot.
        """
        cfg = self.cfg
        n, H = env.n, env.max_horizon
        tr = {
            "obs": np.zeros((n, H, self.obs_dim), np.float32),
            "action": np.zeros((n, H), np.int64),
            "reward": np.zeros((n, H), np.float32),
            "next_obs": np.zeros((n, H, self.obs_dim), np.float32),
            "done": np.zeros((n, H), np.bool_),
            "mask": np.zeros((n, H, self.n_actions), np.bool_),
            "next_mask": np.zeros((n, H, self.n_actions), np.bool_),
        }
        valid = np.zeros((n, H), np.bool_)
        returns = np.zeros(n, np.float64)
        obs, mask = env.reset(seed=seed)
        alive = np.ones(n, np.bool_)
        for t in range(H):
            if z_update is not None and t > 0:
                z = z_update(tr, valid, t)
            act_mask = np.asarray(mask, np.bool_) | ~alive[:, None]  # ended slots: any action is ignored
            actions = self.sac.act(self._tensor(obs, torch.float32), self._tensor(act_mask), z,
                                   generator=self.gen, temperature=temperature).cpu().numpy()
            next_obs, reward, terminated, truncated, next_mask = env.step(actions)
            ended = np.asarray(terminated, np.bool_) | np.asarray(truncated, np.bool_)
            no_bootstrap = ended if cfg.terminal_on_truncation else np.asarray(terminated, np.bool_)
            tr["obs"][:, t], tr["action"][:, t], tr["reward"][:, t] = obs, actions, reward
            tr["next_obs"][:, t], tr["done"][:, t] = next_obs, no_bootstrap
            tr["mask"][:, t], tr["next_mask"][:, t] = mask, next_mask
            valid[:, t] = alive
            returns += np.where(alive, reward, 0.0)
            alive &= ~ended
            obs, mask = next_obs, next_mask
            if not alive.any():
                break
        return tr, valid, returns

    # ------------------------------------------------------------------------------------------
    # task inference
    # ------------------------------------------------------------------------------------------

    def _context_tensor(self, data: dict[str, np.ndarray]) -> torch.Tensor:
        return make_context(
            self._tensor(data["obs"]), self._tensor(data["action"]), self._tensor(data["reward"]),
            self._tensor(data["next_obs"]), self.n_actions, self.cfg.use_next_obs_in_context,
        )

    def posterior(self, data: dict[str, np.ndarray], valid: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
        """q(z | c) as (mu, var), each (T, L), for context arrays (T, N, ...) with ``valid`` (T, N)."""
        assert self.encoder is not None
        return self.encoder(self._context_tensor(data), self._tensor(valid))

    def sample_z(self, n: int, data: dict | None = None, valid: np.ndarray | None = None, mean: bool = False):
        """z (n, L) from the prior (``data`` None) or the posterior; None when latent_dim == 0.

        ``mean``: return the mean (of the prior: zeros) instead of a sample.
        """
        if self.encoder is None:
            return None
        if data is None:
            mu = torch.zeros(n, self.cfg.z_dim, device=self.device)
            if mean:
                return mu
            var = torch.ones_like(mu)
        else:
            with torch.no_grad():
                mu, var = self.posterior(data, valid)
            if mean:
                return mu
        return ContextEncoder.sample(mu, var, self.gen)

    # ------------------------------------------------------------------------------------------
    # meta-training
    # ------------------------------------------------------------------------------------------

    def collect(self, task_ids: Sequence[int], n_prior: int, n_posterior: int, n_extra_posterior: int) -> np.ndarray:
        """PEARL's data collection for ``task_ids`` in lockstep; returns the mean return per episode."""
        task_ids = np.asarray(task_ids, np.int64)
        for t in task_ids:
            self.context.clear(int(t))
        env = self._env([self.train_tasks[t] for t in task_ids])
        returns = []
        for kind, count in (("prior", n_prior), ("posterior", n_posterior), ("extra", n_extra_posterior)):
            for _ in range(count):
                z = self._privileged_z(task_ids)
                if z is None:  # inferred: the prior, or the posterior of the task's context so far
                    prior = kind == "prior" or self.encoder is None or (self.context.size[task_ids] == 0).any()
                    z = self.sample_z(len(task_ids), *(() if prior else self.context.all(task_ids)))
                tr, valid, ret = self.rollout(env, z)  # the policy as trained: it explores
                self.env_steps += int(valid.sum())
                if self._returns_to_go is not None:
                    self._returns_to_go.append(returns_to_go(tr["reward"], valid, self.cfg.gamma)[valid])
                self.replay.add_rollouts(task_ids, n_step_transitions(tr, valid, self.cfg.n_step, self.cfg.gamma), valid)
                if kind != "extra":
                    self.context.add_rollouts(task_ids, tr, valid)
                returns.append(ret.mean())
        return np.asarray(returns)

    def gradient_step(self) -> dict[str, torch.Tensor]:
        """One update of encoder, critics, actor and temperature on a meta-batch of tasks."""
        cfg = self.cfg
        n_train = len(self.train_tasks)
        tasks = self.rng.choice(n_train, cfg.meta_batch_size, replace=n_train < cfg.meta_batch_size)
        batch_np = self.replay.sample(tasks, cfg.batch_size, self.rng)
        batch = {k: self._tensor(v) for k, v in batch_np.items()}

        known = self._privileged_z(tasks)
        if known is not None:
            return self.sac.update(batch, known)
        if self.encoder is None:
            return self.sac.update(batch)
        ctx, ctx_valid = self.context.sample_without_replacement(tasks, cfg.context_batch_size, self.rng)
        if cfg.context_subsample:
            ctx_valid = random_prefix(ctx_valid, self.rng)
        mu, var = self.posterior(ctx, ctx_valid)  # (T, L), with grad
        z = ContextEncoder.sample(mu, var, self.gen)  # one z per task, shared by its RL batch
        kl = kl_to_standard_normal(mu, var).mean()
        extra = cfg.kl_lambda * kl
        decoder_loss = None
        if cfg.decoder_lambda > 0:
            slots = self.encoder.slots
            inputs = slots.inputs(make_context(batch["obs"], batch["action"], batch["reward"], batch["next_obs"],
                                               self.n_actions, True))
            decoder_loss = self.encoder.decoder.loss(inputs, z[:, self.encoder.flat_dim:])
            extra = extra + cfg.decoder_lambda * decoder_loss
        stats = self.sac.update(batch, z, critic_extra_loss=extra, extra_optimizers=(self.encoder_opt,))
        stats["kl"] = kl.detach()
        if decoder_loss is not None:
            stats["decoder_loss"] = decoder_loss.detach()
        return stats

    def train_iteration(self, stop: Callable[[], bool] | None = None) -> dict[str, float]:
        """Collect (PEARL schedule), then ``num_grad_steps_per_iteration`` updates; returns means.

        ``stop``: polled between gradient steps; when it returns True, raises ``IterationAborted``."""
        cfg = self.cfg
        n_train = len(self.train_tasks)
        n_collect = min(cfg.num_tasks_per_collect, n_train)
        # Initial collection for every task without data (the first iteration, or after loading a
        # checkpoint, which holds no buffers).
        empty = np.flatnonzero(self.replay.size == 0)
        first = self.iteration == 0 and len(empty) == n_train
        if first and cfg.q_init_return:
            self._returns_to_go = []
        if cfg.num_initial_episodes > 0:
            for start in range(0, len(empty), n_collect):
                self.collect(empty[start:start + n_collect], cfg.num_initial_episodes, 0, 0)
        if first and cfg.q_init_return and self._returns_to_go:
            # in reward_scale units, as the critics' targets
            self.sac.set_critic_level(cfg.reward_scale * float(np.concatenate(self._returns_to_go).mean()))
        self._returns_to_go = None
        task_ids = self.rng.choice(n_train, n_collect, replace=False)
        returns = self.collect(task_ids, cfg.num_episodes_prior, cfg.num_episodes_posterior,
                               cfg.num_extra_rl_episodes_posterior)
        if (self.replay.size == 0).any():
            raise RuntimeError("some training tasks have no data: set num_initial_episodes >= 1")
        logs: dict[str, list[torch.Tensor]] = {}
        for _ in range(cfg.num_grad_steps_per_iteration):
            if stop is not None and stop():
                raise IterationAborted
            for k, v in self.gradient_step().items():
                logs.setdefault(k, []).append(v)
        self.iteration += 1
        out = {k: float(torch.stack(v).mean()) for k, v in logs.items()}
        out.update(iteration=self.iteration, env_steps=self.env_steps,
                   collect_return=float(returns.mean()) if len(returns) else float("nan"))
        return out

    # ------------------------------------------------------------------------------------------
    # meta-test
    # ------------------------------------------------------------------------------------------

    @torch.no_grad()
    def meta_test(
        self,
        tasks: Sequence[Any],
        n_context_episodes: int = 3,
        n_eval_rollouts: int = 1,
        temperature: float | None = None,
        seed: int | None = None,
    ) -> np.ndarray:
        """Returns (n_tasks, n_context_episodes + 1): mean return after 0, 1, ... context episodes.

        For each k, ``n_eval_rollouts`` episodes are run with fresh z ~ q(z | first k episodes)
        (prior for k = 0; with ``cfg.eval_online_context`` re-inferred after every step from those and the
        episode so far); the first of them becomes the (k+1)-th context episode. Actions are
        sampled at ``temperature`` (default ``cfg.eval_temperature``; 0 = argmax over legal actions).
        """
        if n_eval_rollouts < 1:
            raise ValueError(f"n_eval_rollouts must be >= 1, got {n_eval_rollouts}")
        temp = self.cfg.eval_temperature if temperature is None else float(temperature)
        n = len(tasks)
        env = self._env(tasks)
        context = MultiTaskBuffer(n, max(n_context_episodes, 1) * env.max_horizon, self.obs_dim, self.n_actions)
        results = np.zeros((n, n_context_episodes + 1))
        ids = np.arange(n)
        first = True
        for k in range(n_context_episodes + 1):
            total = np.zeros(n)
            for r in range(n_eval_rollouts):
                z = self._privileged_z(tasks=tasks)
                if z is None:
                    z = (self.sample_z(n, mean=self.cfg.eval_prior_mean) if k == 0
                         else self.sample_z(n, *context.all(ids), mean=self.cfg.eval_posterior_mean))
                online = ((lambda tr, valid, t, past=context.all(ids): self.infer_online(  # past: this step's context
                    *with_episode_so_far(past, tr, valid, t))) if self.inferred_online else None)
                tr, valid, ret = self.rollout(env, z, temperature=temp, seed=seed if first else None, z_update=online)
                first = False
                total += ret
                if r == 0 and k < n_context_episodes:
                    context.add_rollouts(ids, tr, valid)
            results[:, k] = total / n_eval_rollouts
        return results

    @property
    def inferred_online(self) -> bool:
        """Whether meta-test re-infers z within the episode: ``cfg.eval_online_context`` with an encoder."""
        return self.cfg.eval_online_context and self.encoder is not None and not self.privileged

    def infer_online(self, data: dict[str, np.ndarray], valid: np.ndarray) -> torch.Tensor:
        """Online inference's z from a context that ends with the episode so far (arrays (n, N, ...)): a
        posterior sample, or its mean with ``cfg.eval_posterior_mean``."""
        return self.sample_z(len(valid), data, valid, mean=self.cfg.eval_posterior_mean)

    # ------------------------------------------------------------------------------------------
    # checkpoints (hhrc_suite.training.checkpoint)
    # ------------------------------------------------------------------------------------------

    def state_dict(self, resume: bool = False) -> dict:
        return checkpoint.trainer_state(self, resume)

    def save_checkpoint(self, path: str | os.PathLike, resume: bool = False) -> None:
        """Networks, optimizers, config and counters, written atomically; ``resume`` adds the buffers and
        generator states that let training continue exactly."""
        checkpoint.save(self, path, resume)

    @staticmethod
    def read_checkpoint(path: str | os.PathLike) -> dict:
        """Load and validate the outer structure of a checkpoint (``weights_only=True``)."""
        return checkpoint.read(path)

    @staticmethod
    def checkpoint_config(path: str | os.PathLike) -> PearlConfig:
        """The config a checkpoint was trained with."""
        return checkpoint.config_of(checkpoint.read(path), path)

    @classmethod
    def from_checkpoint(
        cls,
        path: str | os.PathLike,
        train_tasks: Sequence[Any],
        env_factory: Callable[[Sequence[Any], int], Any] | None = None,
        device: str | None = None,
    ) -> "PearlTrainer":
        """A trainer built with the checkpoint's own config (optionally on another device), restored.
        The file is read once."""
        ckpt = checkpoint.read(path)
        cfg = checkpoint.config_of(ckpt, path)
        if device is not None:
            cfg = dataclasses.replace(cfg, device=device)
        trainer = cls(cfg, train_tasks, env_factory)
        checkpoint.restore(trainer, ckpt, path)
        return trainer

    def load_checkpoint(self, path: str | os.PathLike, strict: bool = True) -> None:
        """Restore a checkpoint file into this trainer (read once).

        ``strict``: every config field must match except the runtime ones; otherwise only the
        fields that shape the networks (``ARCHITECTURE_FIELDS``) must.
        """
        checkpoint.restore(self, checkpoint.read(path), path, strict)
