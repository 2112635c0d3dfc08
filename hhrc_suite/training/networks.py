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
