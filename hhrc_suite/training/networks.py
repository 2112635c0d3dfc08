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
        h'_c  = relu(C h_c + D mean_c' h_c')   widths: hidden_sizes (one for both layers, or two)
        out_c = w . h'_c

    which is equivariant under any permutation of the colors; the mean lets
    colors interact. The global part (B g) and the pooled part (D mean) are
    computed once per row, not once per color, which keeps the cost near a
    plain MLP's. `color_index` (n_colors, F) and `global_index` (G,) select
    features from the observation; inputs past `obs_dim` (the task latent) are global.
    With `slots` (a `SlotAttention`), the last `slots.latent_size` inputs are the slot latents:
    its per-color prediction joins the color features and its pooled slot embedding the global ones.
    """

    def __init__(self, obs_dim: int, latent_dim: int, color_index, global_index, hidden_sizes: Sequence[int],
                 film: bool = False, slots: "SlotAttention | None" = None, extra_actions: int = 0):
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.register_buffer("color_index", torch.as_tensor(color_index, dtype=torch.long), persistent=False)
        self.register_buffer("global_index", torch.as_tensor(global_index, dtype=torch.long), persistent=False)
        if len(hidden_sizes) not in (1, 2) or any(int(h) < 1 for h in hidden_sizes):
            raise ValueError(f"ColorEquivariantNet: hidden_sizes must be 1 width (both layers) or 2, got {hidden_sizes!r}")
        width, width2 = int(hidden_sizes[0]), int(hidden_sizes[-1])
        # With slot attention, z's slot part is read by `slots`; the rest of z (the flat part) is global.
        self.slots = slots
        self.flat_latent = int(latent_dim) - (slots.latent_size if slots is not None else 0)
        n_color = self.color_index.shape[1] + (slots.heads if slots is not None else 0)
        n_shared = len(self.global_index) + self.flat_latent + (slots.width if slots is not None else 0)
        self.color_in = nn.Linear(n_color, width)
        self.global_in = nn.Linear(n_shared, width, bias=False)
        self.gain = None
        if film:  # zero-initialised: the net starts as the additive one
            self.gain = nn.Linear(n_shared, width, bias=False)
            nn.init.zeros_(self.gain.weight)
        self.mix = nn.Linear(width, width2)
        self.pool = nn.Linear(width, width2, bias=False)
        self.out = nn.Linear(width2, 1)
        # actions after the colors (the game's WAIT): read from the color-pooled features
        self.extra_out = nn.Linear(width2, extra_actions) if extra_actions else None

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        # Only the latent may carry a gradient (PEARL's encoder); cutting it from the observation
        # spares the backward pass of the gathers below.
        obs, latent = x[..., : self.obs_dim].detach(), x[..., self.obs_dim :]
        color_x = obs[..., self.color_index]
        shared = [obs[..., self.global_index], latent[..., : self.flat_latent]]
        if self.slots is not None:
            fit, pooled = self.slots(obs, latent[..., self.flat_latent :])
            color_x = torch.cat([color_x, fit], dim=-1)
            shared.append(pooled)
        shared = torch.cat(shared, dim=-1)
        per_color = self.color_in(color_x)
        if self.gain is not None:
            per_color = per_color * (1.0 + self.gain(shared).unsqueeze(-2))
        h = torch.relu(per_color + self.global_in(shared).unsqueeze(-2))
        h = torch.relu(self.mix(h) + self.pool(h.mean(dim=-2)).unsqueeze(-2))
        out = self.out(h).squeeze(-1)
        if self.extra_out is not None:
            out = torch.cat([out, self.extra_out(h.mean(dim=-2))], dim=-1)
        return out


class SlotAttention(nn.Module):
    """Which sub-goal slot is h2 on? Attention over the open slots, with each slot's task latent.

    h2's order is a permutation of the sub-goal slots, so the question has the same form for
    every slot: one small network, shared over slots, scores each open slot from its status
    (present, done, progress, open count, visibly started, ruled out by a refusal) and its part
    of z; a softmax over the open slots (one per head) weighs them. Returned per color: the
    weighted share of slots that accept it (a predicted "fits h2's current sub-goal"), and the
    weighted slot embedding as a global feature. With z holding each slot's place in the order,
    one linear score (minus the rank) picks the next slot; the net is equivariant over slots.
    """

    def __init__(self, status_index, accept_index, refused_index, slot_latent_dim: int, width: int = 32,
                 heads: int = 2):
        super().__init__()
        self.register_buffer("status_index", torch.as_tensor(status_index, dtype=torch.long), persistent=False)
        self.register_buffer("accept_index", torch.as_tensor(accept_index, dtype=torch.long), persistent=False)
        self.register_buffer("refused_index", torch.as_tensor(refused_index, dtype=torch.long), persistent=False)
        self.n_slots = self.status_index.shape[0]
        self.slot_latent_dim = int(slot_latent_dim)
        self.latent_size = self.n_slots * self.slot_latent_dim
        self.width, self.heads = int(width), int(heads)
        self.embed = nn.Linear(self.status_index.shape[1] + 2 + self.slot_latent_dim, self.width)
        self.score = nn.Linear(self.width, self.heads)

    def forward(self, obs: torch.Tensor, slot_z: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """obs (..., D), slot_z (..., S * k) -> fit (..., C, heads), pooled (..., width)."""
        status, accepts, open_, started, ruled_out = slot_status(obs, self.status_index, self.accept_index,
                                                                 self.refused_index)
        z = slot_z.reshape(*slot_z.shape[:-1], self.n_slots, self.slot_latent_dim)
        e = torch.relu(self.embed(torch.cat([status, started, ruled_out, z], dim=-1)))  # (..., S, W)
        logits = self.score(e).masked_fill(open_ == 0, -1e9)  # (..., S, H)
        w = torch.softmax(logits, dim=-2) * open_  # no open slot: all weights 0
        fit = (accepts.unsqueeze(-1) * w.unsqueeze(-2)).sum(dim=-3)  # (..., C, H)
        pooled = (w.mean(dim=-1, keepdim=True) * e).sum(dim=-2)
        return fit, pooled


def slot_status(obs: torch.Tensor, status_index, accept_index, refused_index):
    """Per sub-goal slot, from the observation: status (..., S, 4), accepts (..., S, C) 0/1, and
    (..., S, 1) flags open (present, not done), started (open, partly built), ruled out (accepts
    a color h2 refused since its last sub-goal was finished)."""
    status = obs[..., status_index]
    accepts = (obs[..., accept_index] > 0).to(obs.dtype)
    open_ = status[..., 0:1] * (1.0 - status[..., 1:2])
    started = open_ * (status[..., 2:3] > 0).to(obs.dtype)
    refused = obs[..., refused_index].unsqueeze(-2)  # (..., 1, C)
    ruled_out = (accepts * refused).amax(dim=-1, keepdim=True)
    return status, accepts, open_, started, ruled_out
