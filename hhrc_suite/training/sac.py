"""Discrete soft actor-critic with an action mask and automatic temperature (Christodoulou 2019).

The policy is a categorical distribution over the legal actions of a state: illegal actions get
exactly zero probability and the entropy is taken over the legal ones only. Every network takes an
optional task latent ``z`` concatenated to the observation (PEARL); ``z=None`` is plain SAC.

Shapes: any leading batch dimensions work, e.g. (B, .) for one task or (T, B, .) for T tasks
updated together in one tensor op.

    critic target   y = r_scaled + gamma (1 - d) sum_a pi(a|s') [min Q'(s', a) - alpha log pi(a|s')]
    critic loss     (Q1(s, a) - y)^2 + (Q2(s, a) - y)^2
    actor loss      sum_a pi(a|s) [alpha log pi(a|s) - min Q(s, a)]
    alpha loss      log(alpha) * (H(pi(.|s)) - ratio * log(n_legal(s)))   (states with >1 legal action)
"""

from __future__ import annotations

import copy
import math

import torch
from torch import nn

from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.networks import (
    ColorEquivariantNet,
    SlotAttention,
    broadcast_latent,
    mlp,
    with_latent,
)


# ---------------------------------------------------------------------------------------------
# Pure functions (unit-tested against hand-computed values)
# ---------------------------------------------------------------------------------------------


def masked_log_softmax(logits: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Return ``(probs, log_probs)`` of the categorical over legal actions.

    Illegal actions get probability exactly 0 and log-probability 0 (not -inf), so that
    ``probs * log_probs`` and ``probs * Q`` sums stay finite. Raises ``ValueError`` if a row has
    no legal action.
    """
    mask = mask.bool()
    if mask.shape != logits.shape:
        raise ValueError(f"action mask shape {tuple(mask.shape)} != logits shape {tuple(logits.shape)}")
    if not bool(mask.any(dim=-1).all()):
        bad = (~mask.any(dim=-1)).nonzero()[:5].tolist()
        raise ValueError(f"action mask has a row with no legal action (first such rows: {bad})")
    log_probs = torch.log_softmax(logits.masked_fill(~mask, float("-inf")), dim=-1)
    log_probs = torch.where(mask, log_probs, torch.zeros_like(log_probs))
    probs = torch.where(mask, log_probs.exp(), torch.zeros_like(log_probs))
    return probs, log_probs


def entropy(probs: torch.Tensor, log_probs: torch.Tensor) -> torch.Tensor:
    """Entropy over the last dimension (illegal actions contribute 0 by construction)."""
    return -(probs * log_probs).sum(dim=-1)


def target_entropy(mask: torch.Tensor, ratio: float) -> torch.Tensor:
    """Per-state target entropy ``ratio * log(n_legal)``."""
    return ratio * torch.log(mask.sum(dim=-1).clamp_min(1).to(torch.float32))


def soft_critic_target(
    reward: torch.Tensor,
    done: torch.Tensor,
    next_probs: torch.Tensor,
    next_log_probs: torch.Tensor,
    next_q1: torch.Tensor,
    next_q2: torch.Tensor,
    alpha: torch.Tensor | float,
    gamma: float,
) -> torch.Tensor:
    """y = r + gamma (1 - d) sum_a pi(a|s') [min Q'(s', a) - alpha log pi(a|s')]; SUM over actions."""
    soft_v = (next_probs * (torch.min(next_q1, next_q2) - alpha * next_log_probs)).sum(dim=-1)
    return reward + gamma * (1.0 - done) * soft_v


def actor_loss_fn(
    probs: torch.Tensor, log_probs: torch.Tensor, q_min: torch.Tensor, alpha: torch.Tensor | float
) -> torch.Tensor:
    """mean over states of sum_a pi(a|s) [alpha log pi(a|s) - min Q(s, a)]."""
    return (probs * (alpha * log_probs - q_min)).sum(dim=-1).mean()


def temperature_loss(
    log_alpha: torch.Tensor, ent: torch.Tensor, target_ent: torch.Tensor, weight: torch.Tensor | None = None
) -> torch.Tensor:
    """log(alpha) * (H - H_target), averaged over weighted states.

    Its gradient in log(alpha) is (H - H_target): alpha falls when the policy is more random than
    the target and rises when it is less random.
    """
    gap = (ent - target_ent).detach()
    if weight is None:
        return log_alpha * gap.mean()
    w = weight.to(gap.dtype)
    return log_alpha * (gap * w).sum() / w.sum().clamp_min(1.0)


# ---------------------------------------------------------------------------------------------
# The agent
# ---------------------------------------------------------------------------------------------


class DiscreteSAC(nn.Module):
    """Masked categorical actor, twin Q critics with Polyak targets, learned temperature."""

    def __init__(self, obs_dim: int, n_actions: int, cfg: PearlConfig, latent_dim: int | None = None):
        super().__init__()
        self.cfg = cfg
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.latent_dim = cfg.z_dim if latent_dim is None else int(latent_dim)
        self.actor = self._network()
        self.q1 = self._network()
        self.q2 = self._network()
        self.q1_target = copy.deepcopy(self.q1).requires_grad_(False)
        self.q2_target = copy.deepcopy(self.q2).requires_grad_(False)
        self.log_alpha = nn.Parameter(torch.tensor(math.log(cfg.initial_alpha), dtype=torch.float32))
        self.to(cfg.device)
        # fused=True: one kernel per optimizer step (foreach Adam reads each parameter's step count back
        # as a Python float, 120 syncs a PEARL step; the loop per tensor is slower still)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, fused=True)
        critic_params = [*self.q1.parameters(), *self.q2.parameters()]
        self.critic_opt = torch.optim.Adam(critic_params, lr=cfg.critic_lr, fused=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr, fused=True)

    def _network(self) -> nn.Module:
        cfg = self.cfg
        if cfg.architecture == "mlp":
            return mlp(self.obs_dim + self.latent_dim, self.n_actions, cfg.hidden_sizes)
        from hhrc_suite.tasks import observation as ob

        if self.obs_dim != ob.OBS_DIM:
            raise ValueError(f"architecture 'color_equivariant' reads the hhrc observation ({ob.OBS_DIM} floats), "
                             f"got obs_dim={self.obs_dim}; use architecture='mlp'")
        slots = None
        if cfg.slot_latent_dim > 0 and self.latent_dim > 0:
            slots = SlotAttention(ob.slot_status_index(), ob.slot_accept_index(),
                                  list(range(ob.REFUSED.start, ob.REFUSED.stop)), cfg.slot_latent_dim)
        return ColorEquivariantNet(self.obs_dim, self.latent_dim, ob.color_feature_index(), ob.global_feature_index(),
                                   cfg.hidden_sizes, film=cfg.film, slots=slots,
                                   extra_actions=self.n_actions - ob.MAX_COLORS)

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.exp()

    def optimizers(self) -> dict[str, torch.optim.Optimizer]:
        return {"actor": self.actor_opt, "critic": self.critic_opt, "alpha": self.alpha_opt}

    @torch.no_grad()
    def set_critic_level(self, value: float) -> None:
        """Set the output biases of both critics and their targets to ``value`` (``pearl.q_init_return``):
        every action's Q then starts near ``value`` rather than near 0."""
        for net in (self.q1, self.q2, self.q1_target, self.q2_target):
            heads = [net.out, net.extra_out] if isinstance(net, ColorEquivariantNet) else [net[-1]]
            for head in heads:
                if head is not None:
                    head.bias.fill_(value)

    # --- acting ---------------------------------------------------------------------------------

    def features(self, obs: torch.Tensor):
        """What every network of this agent reads from ``obs`` alone, computed once and shared by the
        actor and the critics (the color-equivariant nets' gathers; the observation itself for an MLP)."""
        if isinstance(self.actor, ColorEquivariantNet):
            return self.actor.observation_features(obs)
        return obs

    def evaluate(self, net: nn.Module, obs: torch.Tensor, z: torch.Tensor | None, features=None) -> torch.Tensor:
        """``net(with_latent(obs, z))`` for one of this agent's networks; ``features``: ``self.features(obs)``."""
        if not isinstance(net, ColorEquivariantNet):
            return net(with_latent(obs, z))
        latent = obs[..., :0] if z is None else broadcast_latent(z, obs)
        return net.forward_parts(self.features(obs) if features is None else features, latent)

    def policy(self, obs: torch.Tensor, mask: torch.Tensor, z: torch.Tensor | None = None, features=None):
        """(probs, log_probs) over actions, masked."""
        return masked_log_softmax(self.evaluate(self.actor, obs, z, features), mask)

    @torch.no_grad()
    def act(
        self,
        obs: torch.Tensor,
        mask: torch.Tensor,
        z: torch.Tensor | None = None,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
        temperature: float = 1.0,
    ) -> torch.Tensor:
        """A legal action per row; returns int64 of shape obs.shape[:-1].

        Sampled from softmax(logits / temperature) over the legal actions (1: the policy itself);
        the argmax when ``deterministic`` or ``temperature == 0``.
        """
        if temperature < 0:
            raise ValueError(f"temperature must be >= 0, got {temperature}")
        logits = self.evaluate(self.actor, obs, z)
        if deterministic or temperature == 0:
            probs, _ = masked_log_softmax(logits, mask)
            return probs.argmax(dim=-1)  # illegal actions have probability 0 < any legal one
        probs, _ = masked_log_softmax(logits / temperature, mask)
        flat = probs.reshape(-1, self.n_actions)
        return torch.multinomial(flat, 1, generator=generator).reshape(probs.shape[:-1])

    # --- learning -------------------------------------------------------------------------------

    def _polyak(self) -> None:
        """`polyak_update` of both target critics as one op over lists built once (the same lerp per tensor)."""
        if getattr(self, "_polyak_lists", None) is None:
            targets = [*self.q1_target.parameters(), *self.q2_target.parameters()]
            sources = [*self.q1.parameters(), *self.q2.parameters()]
            if len(targets) != len(sources):
                raise ValueError(f"polyak: targets have {len(targets)} parameters, critics {len(sources)}")
            self._polyak_lists = (targets, sources)
        with torch.no_grad():
            torch._foreach_lerp_(*self._polyak_lists, self.cfg.tau)

    def critic_loss(self, batch: dict[str, torch.Tensor], z: torch.Tensor | None = None, features=None):
        """Twin-Q TD loss. Gradient flows into ``z`` (PEARL trains its encoder this way).

        ``features``: ``(self.features(obs), self.features(next_obs))`` when the caller has them.
        Returns ``(loss, q_min)`` where ``q_min = min(Q1, Q2)(s, .)`` detached, for the actor.
        """
        cfg = self.cfg
        z_d = None if z is None else z.detach()
        obs, next_obs = batch["obs"], batch["next_obs"]
        obs_f, next_f = (self.features(obs), self.features(next_obs)) if features is None else features
        with torch.no_grad():
            done = batch["done"].to(torch.float32)
            # Terminal next states may carry an empty mask; their value is multiplied by (1 - d) = 0.
            next_mask = batch["next_mask"] | batch["done"].bool().unsqueeze(-1)
            next_probs, next_log_probs = self.policy(next_obs, next_mask, z_d, next_f)
            y = soft_critic_target(
                cfg.reward_scale * batch["reward"], done, next_probs, next_log_probs,
                self.evaluate(self.q1_target, next_obs, z_d, next_f), self.evaluate(self.q2_target, next_obs, z_d, next_f),
                self.alpha, cfg.gamma ** cfg.n_step,  # the replay holds n-step rewards (pearl.n_step_transitions)
            )
        q1_all, q2_all = self.evaluate(self.q1, obs, z, obs_f), self.evaluate(self.q2, obs, z, obs_f)
        a = batch["action"].unsqueeze(-1)
        q1 = q1_all.gather(-1, a).squeeze(-1)
        q2 = q2_all.gather(-1, a).squeeze(-1)
        loss = ((q1 - y) ** 2).mean() + ((q2 - y) ** 2).mean()
        return loss, torch.min(q1_all, q2_all).detach()

    def actor_and_temperature_loss(
        self, batch: dict[str, torch.Tensor], q_min: torch.Tensor, z: torch.Tensor | None = None, features=None
    ):
        """Actor loss (alpha fixed) and temperature loss (policy fixed); ``z`` is detached here."""
        z_d = None if z is None else z.detach()
        mask = batch["mask"]
        probs, log_probs = self.policy(batch["obs"], mask, z_d, features)
        a_loss = actor_loss_fn(probs, log_probs, q_min, self.alpha.detach())
        ent = entropy(probs, log_probs)
        t_ent = target_entropy(mask, self.cfg.target_entropy_ratio)
        t_loss = temperature_loss(self.log_alpha, ent, t_ent, weight=mask.sum(-1) > 1)
        return a_loss, t_loss, ent.detach()

    def update(
        self,
        batch: dict[str, torch.Tensor],
        z: torch.Tensor | None = None,
        critic_extra_loss: torch.Tensor | None = None,
        extra_optimizers: tuple[torch.optim.Optimizer, ...] = (),
    ) -> dict[str, torch.Tensor]:
        """One gradient step: critic (+ extra loss, e.g. PEARL's KL, into ``extra_optimizers``),
        then actor, then temperature, then Polyak-average the target critics."""
        obs_f, next_f = self.features(batch["obs"]), self.features(batch["next_obs"])
        critic_loss, q_min = self.critic_loss(batch, z, (obs_f, next_f))
        total = critic_loss if critic_extra_loss is None else critic_loss + critic_extra_loss
        self.critic_opt.zero_grad(set_to_none=True)
        for opt in extra_optimizers:
            opt.zero_grad(set_to_none=True)
        total.backward()
        self.critic_opt.step()
        for opt in extra_optimizers:
            opt.step()

        a_loss, t_loss, ent = self.actor_and_temperature_loss(batch, q_min, z, obs_f)
        self.actor_opt.zero_grad(set_to_none=True)
        a_loss.backward()
        self.actor_opt.step()
        self.alpha_opt.zero_grad(set_to_none=True)
        t_loss.backward()
        self.alpha_opt.step()

        self._polyak()
        # Detached 0-d tensors, not floats: no device sync per step (call float() to read them).
        return {
            "critic_loss": critic_loss.detach(),
            "actor_loss": a_loss.detach(),
            "alpha": self.alpha.detach(),
            "entropy": ent.mean(),
            "q_mean": q_min.mean(),
        }
