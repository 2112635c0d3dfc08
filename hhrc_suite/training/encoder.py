"""PEARL's permutation-invariant context encoder (Rakelly et al. 2019).

Each context transition c_n = (s, one-hot a, r[, s']) is mapped by one MLP to a Gaussian factor
Psi(z | c_n) = N(mu_n, var_n) (softplus variances); the posterior is their product

    var = 1 / sum_n (1 / var_n),    mu = var * sum_n (mu_n / var_n)

which does not depend on the order of the transitions. An empty context gives the prior N(0, I).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from hhrc_suite.training.networks import mlp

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


class ContextEncoder(nn.Module):
    """MLP over each context transition -> Gaussian factor; product of Gaussians over the context."""

    def __init__(self, context_dim: int, latent_dim: int, hidden_sizes: Sequence[int]):
        super().__init__()
        self.latent_dim = int(latent_dim)
        self.net = mlp(context_dim, 2 * self.latent_dim, hidden_sizes)

    def factors(self, context: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-transition (mu_n, var_n) for context (..., N, context_dim)."""
        out = self.net(context)
        mu, pre_var = out[..., : self.latent_dim], out[..., self.latent_dim :]
        return mu, F.softplus(pre_var)

    def forward(
        self, context: torch.Tensor, valid: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior (mu, var) of shape (..., L) for context (..., N, context_dim); N may be 0."""
        if context.shape[-2] == 0:
            shape = (*context.shape[:-2], self.latent_dim)
            zeros = torch.zeros(shape, dtype=context.dtype, device=context.device)
            return zeros, torch.ones_like(zeros)
        mu, var = self.factors(context)
        return product_of_gaussians(mu, var, valid)

    @staticmethod
    def sample(mu: torch.Tensor, var: torch.Tensor, generator: torch.Generator | None = None) -> torch.Tensor:
        """Reparameterised z = mu + sqrt(var) * eps (differentiable in mu and var)."""
        eps = torch.randn(mu.shape, dtype=mu.dtype, device=mu.device, generator=generator)
        return mu + var.sqrt() * eps
