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
    """One output per color from weights shared over colors (a Deep Sets layer pair).

    Colors are exchangeable in the task family (the palette is shuffled per
    task), so a plain MLP would have to learn the same rule eight times. Here

        h_c   = relu(A x_c + B g)                 x_c: color c's features, g: global features + z
              (film: relu((1 + G g) * (A x_c) + B g), FiLM-style gains from g, so that a
              conjunction of a color feature and the task latent is one unit, not two layers)
        h'_c  = relu(C h_c + D mean_c' h_c')
        out_c = w . h'_c

    which is equivariant under any permutation of the colors; the mean lets
    colors interact. The global part (B g) and the pooled part (D mean) are
    computed once per row, not once per color, which keeps the cost near a
    plain MLP's. `color_index` (n_colors, F) and `global_index` (G,) select
    features from the observation; inputs past `obs_dim` (the task latent) are global.
    """

    def __init__(self, obs_dim: int, latent_dim: int, color_index, global_index, hidden_sizes: Sequence[int],
                 film: bool = False):
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.register_buffer("color_index", torch.as_tensor(color_index, dtype=torch.long), persistent=False)
        self.register_buffer("global_index", torch.as_tensor(global_index, dtype=torch.long), persistent=False)
        width = int(hidden_sizes[0])
        self.color_in = nn.Linear(self.color_index.shape[1], width)
        self.global_in = nn.Linear(len(self.global_index) + int(latent_dim), width, bias=False)
        self.gain = None
        if film:  # zero-initialised: the net starts as the additive one
            self.gain = nn.Linear(len(self.global_index) + int(latent_dim), width, bias=False)
            nn.init.zeros_(self.gain.weight)
        self.mix = nn.Linear(width, width)
        self.pool = nn.Linear(width, width, bias=False)
        self.out = nn.Linear(width, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Only the latent may carry a gradient (PEARL's encoder); cutting it from the observation
        # spares the backward pass of the gathers below.
        obs, latent = x[..., : self.obs_dim].detach(), x[..., self.obs_dim :]
        shared = torch.cat([obs[..., self.global_index], latent], dim=-1)
        per_color = self.color_in(obs[..., self.color_index])
        if self.gain is not None:
            per_color = per_color * (1.0 + self.gain(shared).unsqueeze(-2))
        h = torch.relu(per_color + self.global_in(shared).unsqueeze(-2))
        h = torch.relu(self.mix(h) + self.pool(h.mean(dim=-2)).unsqueeze(-2))
        return self.out(h).squeeze(-1)
