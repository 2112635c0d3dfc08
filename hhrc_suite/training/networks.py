"""Small building blocks shared by SAC and PEARL."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn


def mlp(in_dim: int, out_dim: int, hidden_sizes: Sequence[int]) -> nn.Sequential:
    """ReLU MLP ``in_dim -> hidden_sizes... -> out_dim`` with a linear output layer.

    Works on any number of leading batch dimensions (e.g. (tasks, batch, in_dim)).
    """
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden_sizes:
        layers += [nn.Linear(d, h), nn.ReLU()]
        d = h
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def with_latent(obs: torch.Tensor, z: torch.Tensor | None) -> torch.Tensor:
    """Concatenate a task latent to the observation; ``z=None`` returns ``obs`` unchanged.

    ``z`` may have fewer leading dimensions than ``obs`` (e.g. one z per task, (T, L), for
    obs (T, B, D)): it is broadcast over the missing inner batch dimensions.
    """
    if z is None:
        return obs
    while z.dim() < obs.dim():
        z = z.unsqueeze(-2)
    z = z.expand(*obs.shape[:-1], z.shape[-1])
    return torch.cat([obs, z], dim=-1)


def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- (1 - tau) * target + tau * source, parameter by parameter."""
    with torch.no_grad():
        for tp, sp in zip(target.parameters(), source.parameters(), strict=True):
            tp.lerp_(sp, tau)


class ColorEquivariantNet(nn.Module):
    """One output per color from weights shared over colors (a Deep Sets head).

    Colors are exchangeable in the task family (the palette is shuffled per
    task), so a plain MLP would have to learn the same rule eight times.
    Here each color's logit or Q-value is `rho(h_c, mean_c' h_c')` with
    `h_c = phi(color features_c, global features, z)`: equivariant under any
    permutation of the colors, and the pooled term lets colors interact.
    `color_index` (n_colors, F) and `global_index` (G,) select features from
    the observation; anything past `obs_dim` (the task latent) is global.
    """

    def __init__(self, obs_dim: int, latent_dim: int, color_index, global_index, hidden_sizes: Sequence[int]):
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.register_buffer("color_index", torch.as_tensor(color_index, dtype=torch.long), persistent=False)
        self.register_buffer("global_index", torch.as_tensor(global_index, dtype=torch.long), persistent=False)
        n_color_feat = self.color_index.shape[1]
        in_dim = n_color_feat + len(self.global_index) + int(latent_dim)
        hidden = list(hidden_sizes)
        self.phi = mlp(in_dim, hidden[-1], hidden[:-1])
        self.rho = mlp(2 * hidden[-1], 1, hidden[-1:])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        obs, latent = x[..., : self.obs_dim], x[..., self.obs_dim :]
        per_color = obs[..., self.color_index]  # (..., C, F)
        shared = torch.cat([obs[..., self.global_index], latent], dim=-1)  # (..., G + L)
        shared = shared.unsqueeze(-2).expand(*per_color.shape[:-1], shared.shape[-1])
        h = torch.relu(self.phi(torch.cat([per_color, shared], dim=-1)))
        pooled = h.mean(dim=-2, keepdim=True).expand_as(h)
        return self.rho(torch.cat([h, pooled], dim=-1)).squeeze(-1)
