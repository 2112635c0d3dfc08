"""PEARL's permutation-invariant context encoder (Rakelly et al. 2019).

Each context transition c_n = (s, one-hot a, r[, s']) is mapped by one MLP to a Gaussian factor
Psi(z | c_n) = N(mu_n, var_n) (softplus variances); the posterior is their product

    var = 1 / sum_n (1 / var_n),    mu = var * sum_n (mu_n / var_n)

which does not depend on the order of the transitions. An empty context gives the prior N(0, I).

With ``SlotFactors`` the latent has a structured part: slot_latent_dim dimensions per sub-goal
slot, whose factors one network shared over slots reads from each slot's view of a transition
(its status before and after, whether it accepts the color handed over, how many sub-goals were
done, what happened). A placement into slot s while m sub-goals are done says "s is h2's
(m+1)-th sub-goal" about slot s alone; the product of Gaussians then adds such evidence up per slot.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from hhrc_suite.training.networks import mlp, slot_status, take_features

MIN_VAR = 1e-7  # floor on each factor's variance (as oyster) so that 1/var stays finite


def context_dim(obs_dim: int, n_actions: int, use_next_obs: bool) -> int:
    return obs_dim + n_actions + 1 + (obs_dim if use_next_obs else 0)


def make_context(
    obs: torch.Tensor,
    action: torch.Tensor,
    reward: torch.Tensor,
    next_obs: torch.Tensor,
    n_actions: int,
    use_next_obs: bool = True,
) -> torch.Tensor:
    """Stack transitions into context vectors (..., context_dim): [s, one_hot(a), r, (s')]."""
    parts = [obs, F.one_hot(action.long(), n_actions).to(obs.dtype), reward.unsqueeze(-1).to(obs.dtype)]
    if use_next_obs:
        parts.append(next_obs)
    return torch.cat(parts, dim=-1)


def product_of_gaussians(
    mu: torch.Tensor, var: torch.Tensor, valid: torch.Tensor | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Product of the Gaussian factors along dim -2: (..., N, L) -> (..., L).

    ``valid`` (..., N) bool marks real factors (padding is ignored). Rows with no valid factor
    return the prior N(0, I).
    """
    var = var.clamp_min(MIN_VAR)
    w = torch.ones(mu.shape[:-1], dtype=mu.dtype, device=mu.device) if valid is None else valid.to(mu.dtype)
    w = w.unsqueeze(-1)
    precision = (w / var).sum(dim=-2)
    weighted_mu = (w * mu / var).sum(dim=-2)
    empty = w.sum(dim=-2) == 0  # (..., 1), broadcasts over L
    safe_precision = torch.where(empty, torch.ones_like(precision), precision)
    post_var = torch.where(empty, torch.ones_like(precision), 1.0 / safe_precision)
    post_mu = torch.where(empty, torch.zeros_like(weighted_mu), weighted_mu / safe_precision)
    return post_mu, post_var


def kl_to_standard_normal(mu: torch.Tensor, var: torch.Tensor) -> torch.Tensor:
    """KL(N(mu, diag var) || N(0, I)), summed over the last dimension."""
    return 0.5 * (var + mu**2 - 1.0 - torch.log(var)).sum(dim=-1)


class SlotFactors(nn.Module):
    """Gaussian factors for the slot part of z: (..., N, context_dim) -> (..., N, S * k) twice.

    Reads the hhrc observation layout (`hhrc_suite.tasks.observation`) out of the context vector
    [s, one-hot a, r, s'].
    """

    N_INPUTS = 15  # per slot: status 4 + started + ruled out, next status 4, accepts a, done share, outcome 3

    def __init__(self, obs_dim: int, n_actions: int, slot_latent_dim: int, hidden_sizes: Sequence[int]):
        super().__init__()
        from hhrc_suite.tasks import observation as ob

        if obs_dim != ob.OBS_DIM:
            raise ValueError(f"slot latent reads the hhrc observation ({ob.OBS_DIM} floats), got obs_dim={obs_dim}")
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.register_buffer("status_index", torch.as_tensor(ob.slot_status_index()), persistent=False)
        self.register_buffer("accept_index", torch.as_tensor(ob.slot_accept_index()), persistent=False)
        self.register_buffer("refused_index", torch.arange(ob.REFUSED.start, ob.REFUSED.stop), persistent=False)
        self.outcome = slice(ob.LAST_OUTCOME.start, ob.LAST_OUTCOME.stop)
        self.n_slots = int(self.status_index.shape[0])
        self.slot_latent_dim = int(slot_latent_dim)
        self.latent_size = self.n_slots * self.slot_latent_dim
        self.net = mlp(self.N_INPUTS, 2 * self.slot_latent_dim, hidden_sizes)

    def inputs(self, context: torch.Tensor) -> torch.Tensor:
        """(..., N, S, N_INPUTS): each slot's view of each transition."""
        d, a = self.obs_dim, self.n_actions
        obs, action = context[..., :d], context[..., d:d + a]
        next_obs = context[..., d + a + 1:d + a + 1 + d]
        status, accepts, _, started, ruled_out = slot_status(obs, self.status_index, self.accept_index,
                                                             self.refused_index)
        next_status = take_features(next_obs, self.status_index)
        colors = action[..., : accepts.shape[-1]]  # actions after the colors (WAIT) hand nothing over
        accepts_action = (accepts * colors.unsqueeze(-2)).sum(dim=-1, keepdim=True)
        done_share = status[..., 1].mean(dim=-1, keepdim=True).unsqueeze(-2).expand_as(started)
        outcome = next_obs[..., self.outcome].unsqueeze(-2).expand(*started.shape[:-1], 3)
        return torch.cat([status, started, ruled_out, next_status, accepts_action, done_share, outcome], dim=-1)

    def forward(self, context: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        out = self.net(self.inputs(context))  # (..., N, S, 2k)
        k = self.slot_latent_dim
        mu, var = out[..., :k], F.softplus(out[..., k:])
        return mu.flatten(-2), var.flatten(-2)


class ContextEncoder(nn.Module):
    """MLP over each context transition -> Gaussian factor; product of Gaussians over the context.

    ``slots``: a `SlotFactors` for the slot part of z, which follows the flat part (z = [flat, slots]).
    ``infer_flat`` False (with ``slots``): the flat part is not inferred: its posterior is the prior
    N(0, I) whatever the context (no generic MLP over the whole transition, which can fingerprint the
    training tasks instead of inferring what transfers); only the slot part carries the task.
    """

    def __init__(self, context_dim: int, latent_dim: int, hidden_sizes: Sequence[int],
                 slots: SlotFactors | None = None, infer_flat: bool = True):
        super().__init__()
        if not infer_flat and slots is None:
            raise ValueError("infer_flat=False leaves nothing to infer without a slot part")
        self.flat_dim = int(latent_dim)
        self.slots = slots
        self.infer_flat = bool(infer_flat)
        self.latent_dim = self.flat_dim + (slots.latent_size if slots is not None else 0)
        self.net = mlp(context_dim, 2 * self.flat_dim, hidden_sizes) if self.infer_flat else None

    def factors(self, context: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-transition (mu_n, var_n) for context (..., N, context_dim) (the slot part only when not
        ``infer_flat``)."""
        if not self.infer_flat:
            return self.slots(context)
        out = self.net(context)
        mu, var = out[..., : self.flat_dim], F.softplus(out[..., self.flat_dim :])
        if self.slots is not None:
            slot_mu, slot_var = self.slots(context)
            mu, var = torch.cat([mu, slot_mu], dim=-1), torch.cat([var, slot_var], dim=-1)
        return mu, var

    def forward(
        self, context: torch.Tensor, valid: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior (mu, var) of shape (..., L) for context (..., N, context_dim); N may be 0."""
        if context.shape[-2] == 0:
            shape = (*context.shape[:-2], self.latent_dim)
            zeros = torch.zeros(shape, dtype=context.dtype, device=context.device)
            return zeros, torch.ones_like(zeros)
        mu, var = product_of_gaussians(*self.factors(context), valid)
        if not self.infer_flat:  # the flat part: the prior
            prior = torch.zeros((*mu.shape[:-1], self.flat_dim), dtype=mu.dtype, device=mu.device)
            mu, var = torch.cat([prior, mu], dim=-1), torch.cat([torch.ones_like(prior), var], dim=-1)
        return mu, var

    @staticmethod
    def sample(mu: torch.Tensor, var: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Reparameterised z = mu + sqrt(var) * eps (differentiable in mu and var)."""
        eps = torch.randn(mu.shape, dtype=mu.dtype, device=mu.device, generator=generator)
        return mu + var.sqrt() * eps


# h2's and h1's hidden numbers in the flat part of a privileged z (`privileged_z`), in this order;
# h1's two rates (logit change per unit, |x| <= 5) are divided by 5.
PRIVILEGED_FLAT = ("loyalty", "pickiness", "drop_repeat", "drop_switch", "hesitate", "mispass", "fatigue",
                   "confusion")


def privileged_z(tasks: Sequence, latent_dim: int, slot_latent_dim: int, n_slots: int) -> torch.Tensor:
    """A diagnostic z (n_tasks, latent_dim + n_slots * slot_latent_dim) from each task's true hidden parameters.

    Flat part: ``PRIVILEGED_FLAT`` (h2's loyalty and pickiness, h1's profile), cut or zero-padded to
    ``latent_dim`` (8 holds all). Slot part, per sub-goal slot (the spec's sub-goal list, as in the
    observation): (rank + 1) / n_subgoals of the slot in h2's order, then in h2's alt order (0 for an
    absent slot), zero-padded to ``slot_latent_dim`` (``slot_latent_dim`` 1 keeps the order only). h2's
    disliked colors are not in it: a color-wise latent has no input in the heads (FiLM gains are shared
    over colors), and a refusal shows in the observation.
    """
    out = np.zeros((len(tasks), latent_dim + n_slots * slot_latent_dim), np.float32)
    for i, task in enumerate(tasks):
        h1, h2 = task.h1, task.h2
        values = {"loyalty": 1.0 if h2 is None else h2.loyalty, "pickiness": 0.0 if h2 is None else h2.pickiness}
        for name in PRIVILEGED_FLAT[2:]:
            values[name] = 0.0 if h1 is None else float(getattr(h1, name))
        values["fatigue"] /= 5.0
        values["confusion"] /= 5.0
        flat = [values[name] for name in PRIVILEGED_FLAT][:latent_dim]
        out[i, :len(flat)] = flat
        n = len(task.subgoals)
        if n > n_slots:
            raise ValueError(f"task {task.name!r} has {n} sub-goals, the latent {n_slots} slots")
        index = {sg.name: s for s, sg in enumerate(task.subgoals)}
        orders = [task.order] + ([] if h2 is None else [h2.alt_order])
        if len(orders) == 1:
            orders.append(task.order)  # loyalty 1: the alt order is the order
        for j, order in enumerate(orders[:slot_latent_dim]):
            for rank, name in enumerate(order):
                out[i, latent_dim + index[name] * slot_latent_dim + j] = (rank + 1) / n
    return torch.from_numpy(out)


class SlotDecoder(nn.Module):
    """An auxiliary decoder for the slot latent (variBAD-style reconstruction, opt-in ``pearl.decoder_lambda``).

    PEARL trains its encoder through the critic's TD loss only: a weak, noisy signal about the order.
    This decoder predicts, per open slot that accepts the color handed over, whether the block went
    into that slot, from the slot's view of the state (its status, started, ruled out, accepts the
    color, done share: `SlotFactors.inputs` columns 0-5, 10, 11) and the slot's part of z. Its loss,
    on the RL batch of each task (all the task's episodes, whatever h2's order coin was) with the z
    inferred from the task's context, trains the slot factors directly on what the order decides.
    Nothing in it is privileged: the target is in the transition (the slot's progress rose).
    """

    KNOWN = (0, 1, 2, 3, 4, 5, 10, 11)  # SlotFactors.inputs columns known before the handover's outcome

    def __init__(self, slot_latent_dim: int, hidden_sizes: Sequence[int] = (32,)):
        super().__init__()
        self.slot_latent_dim = int(slot_latent_dim)
        self.register_buffer("known", torch.as_tensor(self.KNOWN), persistent=False)
        self.net = mlp(len(self.KNOWN) + self.slot_latent_dim, 1, hidden_sizes)

    def logits_and_target(self, inputs: torch.Tensor, slot_z: torch.Tensor):
        """inputs (T, B, S, N_INPUTS) from `SlotFactors.inputs`, slot_z (T, S * k) -> logits, target,
        weight, each (T, B, S)."""
        T, B, S = inputs.shape[:3]
        z = slot_z.reshape(T, 1, S, self.slot_latent_dim).expand(T, B, S, self.slot_latent_dim)
        logits = self.net(torch.cat([inputs.index_select(-1, self.known), z], dim=-1)).squeeze(-1)
        placed = (inputs[..., 8] > inputs[..., 2]) | (inputs[..., 7] > inputs[..., 1])
        open_ = (inputs[..., 0] > 0) & (inputs[..., 1] == 0)
        weight = (open_ & (inputs[..., 10] > 0)).to(inputs.dtype)  # a color this open slot accepts was handed over
        return logits, placed.to(inputs.dtype), weight

    def loss(self, inputs: torch.Tensor, slot_z: torch.Tensor) -> torch.Tensor:
        logits, target, weight = self.logits_and_target(inputs, slot_z)
        bce = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
        return (bce * weight).sum() / weight.sum().clamp_min(1.0)
