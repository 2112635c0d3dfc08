"""Small building blocks shared by SAC and PEARL."""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from hhrc_suite.training import color_kernels, slot_kernels
from hhrc_suite.training.head_layers import first_layer_terms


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


def broadcast_latent(z: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
    """z (fewer leading dimensions than obs, e.g. one z per task (T, L) for obs (T, B, D)) expanded
    (a view) to one row per observation: (*obs.shape[:-1], L)."""
    while z.dim() < obs.dim():
        z = z.unsqueeze(-2)
    return z.expand(*obs.shape[:-1], z.shape[-1])


def with_latent(obs: torch.Tensor, z: torch.Tensor | None) -> torch.Tensor:
    """Concatenate a task latent to the observation; ``z=None`` returns ``obs`` unchanged.

    ``z`` may have fewer leading dimensions than ``obs`` (e.g. one z per task, (T, L), for
    obs (T, B, D)): it is broadcast over the missing inner batch dimensions.
    """
    if z is None:
        return obs
    return torch.cat([obs, broadcast_latent(z, obs)], dim=-1)


def take_features(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """``x[..., index]`` (shape (*x.shape[:-1], *index.shape)) as one ``index_select`` over the rows of x: the
    same copied entries, 3-6x faster on the CPU than advanced indexing for the observation's gathers."""
    if x.dim() < 2:
        return x[..., index]
    rows = x.reshape(-1, x.shape[-1])
    return rows.index_select(1, index.reshape(-1)).view(*x.shape[:-1], *index.shape)


def polyak_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """target <- (1 - tau) * target + tau * source, parameter by parameter."""
    targets, sources = list(target.parameters()), list(source.parameters())
    if len(targets) != len(sources):
        raise ValueError(f"polyak_update: target has {len(targets)} parameters, source {len(sources)}")
    with torch.no_grad():
        torch._foreach_lerp_(targets, sources, tau)  # one op for all parameters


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

    def observation_features(self, obs: torch.Tensor) -> tuple:
        """What the net reads from the observation alone: (color features (..., C, F), global features,
        slot status or None). Nets over the same layout may share it (the actor and the critics do)."""
        obs = obs.detach()  # only the latent carries a gradient (PEARL's encoder): the gathers need no backward
        status = None
        if self.slots is not None:
            sl = self.slots  # the same values in one C pass, where built
            fast = slot_kernels.observation_features(obs, self.color_index, self.global_index, sl.status_index,
                                                     sl.accept_index, sl.refused_index)
            if fast is not None:
                return fast
            status = slot_inputs(slot_status(obs, self.slots.status_index, self.slots.accept_index,
                                             self.slots.refused_index))
        return take_features(obs, self.color_index), take_features(obs, self.global_index), status

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.forward_parts(self.observation_features(x[..., : self.obs_dim]), x[..., self.obs_dim :])

    def forward_parts(self, features: tuple, latent: torch.Tensor) -> torch.Tensor:
        """`forward` on ``observation_features(obs)`` and the latent (..., latent_dim) of each row."""
        color_x, glob_x, status = features
        shared = [glob_x, latent[..., : self.flat_latent]]
        if self.slots is not None:
            fit, pooled = self.slots(None, latent[..., self.flat_latent :], status)
            color_x = torch.cat([color_x, fit], dim=-1)
            shared.append(pooled)
        shared = torch.cat(shared, dim=-1)
        # The per-row terms of layer 1, color_in's bias folded in: (A x_c + b) * g + B s = A x_c * g + (B s + b * g)
        g, c1 = first_layer_terms(shared, self.global_in.weight, None if self.gain is None else self.gain.weight,
                                  self.color_in.bias)
        lead, (n_colors, n_feat) = color_x.shape[:-2], color_x.shape[-2:]
        flat = lambda t: None if t is None else t.reshape(-1, t.shape[-1])  # noqa: E731
        out, pooled_h = color_layers(color_x.reshape(-1, n_colors, n_feat), flat(g), flat(c1), self.color_in.weight,
                                     self.mix.weight, self.pool.weight, self.mix.bias, self.out.weight, self.out.bias)
        out = out.view(*lead, n_colors)
        if self.extra_out is not None:
            out = torch.cat([out, self.extra_out(pooled_h.view(*lead, -1))], dim=-1)
        return out


def color_layers(xc, g, c1, color_w, mix_w, pool_w, mix_b, out_w, out_b) -> tuple[torch.Tensor, torch.Tensor]:
    """The per-color part of `ColorEquivariantNet` over rows R: xc (R, C, F), g and c1 (R, W) (g None: no FiLM)
    -> per-color outputs (R, C) and the color mean of the second layer (R, W2).

    The (R, C, W) tensors dominate the cost, in memory traffic rather than FLOPs: `ColorLayers` computes
    them with in-place ops and a hand-written backward (about half the passes of autograd's); without
    a gradient the forward alone runs.
    """
    args = (xc, g, c1, color_w, mix_w, pool_w, mix_b, out_w, out_b)
    if torch.is_grad_enabled() and any(t is not None and t.requires_grad for t in args):
        return ColorLayers.apply(*args)
    return color_layers_forward(*args, keep=False)[0]


# Rows per chunk of the color layers: a (rows, C, W) float32 chunk of about 256 KB, so that the few
# a chunk needs stay in a core's L2 cache; whole (R, C, W) tensors (2 MB a net at the default batch)
# go through memory at every elementwise pass, which made those passes most of a gradient step.
CHUNK_BYTES = 256 * 1024


def row_chunks(rows: int, per_row: int) -> list[slice]:
    step = max(1, CHUNK_BYTES // (4 * per_row))
    return [slice(r, min(rows, r + step)) for r in range(0, rows, step)]


def color_layers_forward(xc, g, c1, color_w, mix_w, pool_w, mix_b, out_w, out_b, keep: bool):
    """h1 = relu(A x_c * g + c1), h2 = relu(M h1_c + P mean_c h1 + m), out_c = w . h2_c + b (see
    ColorEquivariantNet), chunk by chunk of rows. Returns ((out, mean_c h2), saved) with saved =
    (A x_c or None without FiLM, h1, mean_c h1, h2) when ``keep`` (for the backward), else None."""
    R, C, F_ = xc.shape
    W, W2 = color_w.shape[0], mix_w.shape[0]
    chunks = row_chunks(R, C * max(W, W2))
    n_max = chunks[0].stop if chunks else 0
    out, m1, m2 = xc.new_empty(R, C), xc.new_empty(R, W), xc.new_empty(R, W2)
    fused = color_kernels.usable((W, W2), g, c1)  # the C passes (color_kernels) where built, else the torch ops
    if keep:
        h1_all, h2_all = xc.new_empty(R, C, W), xc.new_empty(R, C, W2)
        pre_all = xc.new_empty(R, C, W) if g is not None else h1_all  # without FiLM pre becomes h1 in place
    else:  # one set of chunk buffers, reused
        h1_all, h2_all = xc.new_empty(n_max, C, W), xc.new_empty(n_max, C, W2)
        pre_all = h1_all
    if fused and color_kernels.loops_usable(xc, color_w, mix_w, pool_w, mix_b, out_w, out_b) and c_loops_agree():
        # the loop below in one C call: the same products (torch's sgemm_, ATen's arguments) and passes, same bits
        color_kernels.color_forward(xc, g, c1, color_w, mix_w, pool_w, mix_b, out_w, out_b, out, m1, m2, pre_all,
                                    h1_all, h2_all, xc.new_empty(n_max, W2), max(1, n_max), keep)
        chunks = []
    for sl in chunks:
        n = sl.stop - sl.start
        bsl = sl if keep else slice(0, n)
        pre = torch.mm(xc[sl].reshape(n * C, F_), color_w.t(), out=pre_all[bsl].view(n * C, W)).view(n, C, W)
        h1 = pre if g is None else h1_all[bsl]
        if fused:  # one pass: the ops below, bit for bit
            color_kernels.film_relu_mean(pre, None if g is None else g[sl], c1[sl], h1, m1[sl])
        else:
            if g is None:
                pre.add_(c1[sl].unsqueeze(1))
            else:
                torch.addcmul(c1[sl].unsqueeze(1), pre, g[sl].unsqueeze(1), out=h1)
            torch.sum(h1.relu_(), dim=1, out=m1[sl]).mul_(1.0 / C)
        c2 = torch.addmm(mix_b, m1[sl], pool_w.t())
        h2 = torch.mm(h1.view(n * C, W), mix_w.t(), out=h2_all[bsl].view(n * C, W2)).view(n, C, W2)
        if fused:
            color_kernels.film_relu_mean(h2, None, c2, h2, m2[sl])
        else:
            torch.sum(h2.add_(c2.unsqueeze(1)).relu_(), dim=1, out=m2[sl]).mul_(1.0 / C)
        torch.addmm(out_b, h2.view(n * C, W2), out_w.t(), out=out[sl].view(n * C, 1))
    saved = (pre_all if g is not None else None, h1_all, m1, h2_all) if keep else None
    return (out, m2), saved


_loops_agree: bool | None = None  # None: not checked yet in this process


def c_loops_agree() -> bool:
    """Whether the C chunk loops (`color_kernels.color_forward` / `color_backward`) give the Python loop's bits here:
    checked once per process on a small random problem (FiLM on and off, several chunks; outputs, the forward
    without gradient and every gradient). A BLAS that is not the one torch's matmuls call would fail it; then the
    Python loop runs (with a warning), so that a run's bits do not depend on the path."""
    global _loops_agree, CHUNK_BYTES
    if _loops_agree is None:
        _loops_agree = True  # the check itself runs both paths
        gen = torch.Generator().manual_seed(12345)
        R, C, F_, W, W2 = 23, 3, 5, 32, 64
        loops, chunk_bytes = color_kernels.LOOPS, CHUNK_BYTES
        agree = True
        try:
            with torch.enable_grad():  # it may first be asked inside a Function's forward, where grad is off
                CHUNK_BYTES = 4 * C * W2 * 7  # chunks of 7 rows: 7, 7, 7, 2
                for film in (True, False):
                    shapes = [(R, C, F_), (R, W) if film else None, (R, W), (W, F_), (W2, W), (W2, W), (W2,), (1, W2),
                              (1,)]
                    base = [None if sh is None else torch.randn(sh, generator=gen) for sh in shapes]
                    d_out, d_m2 = torch.randn(R, C, generator=gen), torch.randn(R, W2, generator=gen)
                    runs = []
                    for on in (True, False):
                        color_kernels.LOOPS = on
                        args = [None if t is None else t.clone().requires_grad_(True) for t in base]
                        out, m2 = ColorLayers.apply(*args)
                        used = [t for t in args if t is not None]
                        grads = torch.autograd.grad((out * d_out).sum() + (m2 * d_m2).sum(), used)
                        with torch.no_grad():
                            plain = color_layers_forward(*base, keep=False)[0]
                        runs.append([out, m2, *plain, *grads])
                    agree = agree and all(a.shape == b.shape and torch.equal(a.detach().view(torch.int32),
                                                                              b.detach().view(torch.int32))
                                          for a, b in zip(*runs))
        finally:
            color_kernels.LOOPS, CHUNK_BYTES = loops, chunk_bytes
        _loops_agree = agree
        if not agree:
            import warnings

            warnings.warn("the color layers' C loops do not give the torch matmuls' bits on this machine (another "
                          "BLAS?); using the Python loop", RuntimeWarning, stacklevel=2)
    return _loops_agree


def relu_grad_(grad: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """grad <- grad * (out > 0) in place, for out = relu(.) (aten's kernel: a bool mask is far slower on CPU)."""
    return torch.ops.aten.threshold_backward.grad_input(grad, out, 0.0, grad_input=grad)


class ColorLayers(torch.autograd.Function):
    """`color_layers_forward` with its backward written out, chunk by chunk, in reused buffers."""

    @staticmethod
    def forward(ctx, xc, g, c1, color_w, mix_w, pool_w, mix_b, out_w, out_b):
        (out, m2), (pre, h1, m1, h2) = color_layers_forward(xc, g, c1, color_w, mix_w, pool_w, mix_b, out_w, out_b,
                                                            keep=True)
        ctx.save_for_backward(xc, g, pre, h1, m1, h2, color_w, mix_w, pool_w, out_w)
        return out, m2

    @staticmethod
    def backward(ctx, d_out, d_m2):
        xc, g, pre, h1, m1, h2, color_w, mix_w, pool_w, out_w = ctx.saved_tensors
        R, C, W = h1.shape
        W2, F_ = h2.shape[-1], xc.shape[-1]
        need = ctx.needs_input_grad
        d_out = d_out.contiguous()
        dm2 = xc.new_zeros(R, W2) if d_m2 is None else (d_m2 * (1.0 / C)).contiguous()
        # color_w's gradient is summed transposed, (F, W): MKL's faster orientation for these products (F = 12-14)
        grads = {"out_w": xc.new_zeros(1, W2), "mix_w": xc.new_zeros(W2, W), "color_w": xc.new_zeros(F_, W),
                 "c2": xc.new_empty(R, W2), "c1": xc.new_empty(R, W),
                 "g": xc.new_empty(R, W) if g is not None and need[1] else None,
                 "xc": xc.new_empty(R, C, F_) if need[0] else None}
        chunks = row_chunks(R, C * max(W, W2))
        n_max = chunks[0].stop if chunks else 0
        bufs = (xc.new_empty(n_max, C, W2), xc.new_empty(n_max, C, W), xc.new_empty(F_ * n_max * C))
        fused = color_kernels.usable((W, W2), g, out_w, d_out, dm2)
        if fused and color_kernels.loops_usable(xc, pre, h1, h2, color_w, mix_w, pool_w) and c_loops_agree():
            # the chunk loop below in one C call (same products, passes and order of the weight-gradient sums)
            color_kernels.color_backward(d_out, dm2, xc, g, pre, h1, h2, color_w, mix_w, pool_w, out_w, grads["out_w"],
                                         grads["mix_w"], grads["color_w"], grads["c2"], grads["c1"], grads["g"],
                                         grads["xc"], *bufs, xc.new_empty(n_max, W), max(1, n_max))
            chunks = []
        for sl in chunks:
            color_layers_backward_chunk(sl, grads, bufs, d_out, dm2, (xc, g, pre, h1, h2),
                                        (color_w, mix_w, pool_w, out_w), fused)
        d_pool_w = torch.mm(grads["c2"].t(), m1)
        return (grads["xc"], grads["g"], grads["c1"], grads["color_w"].t().contiguous(), grads["mix_w"], d_pool_w,
                grads["c2"].sum(dim=0), grads["out_w"], d_out.sum().view(1))


def color_layers_backward_chunk(sl: slice, grads: dict, bufs: tuple, d_out, dm2, saved: tuple, weights: tuple,
                                fused: bool = False) -> None:
    """One chunk of rows of `ColorLayers.backward`: fills grads' per-row entries, adds to its weight grads.
    ``fused``: the elementwise passes in C (`color_kernels`: the same float ops)."""
    xc, g, pre, h1, h2 = saved
    color_w, mix_w, pool_w, out_w = weights
    n, C, W, W2 = sl.stop - sl.start, h1.shape[1], h1.shape[2], h2.shape[2]
    h1, h2 = h1[sl], h2[sl]
    acc = grads["out_w"]  # addmm(out=) adds in place and counts as a matmul (addmm_ escapes FlopCounterMode)
    torch.addmm(acc, d_out[sl].reshape(1, n * C), h2.reshape(n * C, W2), out=acc)
    # d h2 = d_out_c w + d(mean h2) / C, then through the relu; its color sum is d(c2)
    dq, d_c2 = bufs[0][:n], grads["c2"][sl]
    if fused:
        color_kernels.relu_grad_sum(d_out[sl], out_w, dm2[sl], h2, dq, d_c2)
    else:
        torch.addcmul(dm2[sl].unsqueeze(1), d_out[sl].unsqueeze(-1), out_w.view(1, 1, W2), out=dq)
        torch.sum(relu_grad_(dq, h2), dim=1, out=d_c2)
    torch.addmm(grads["mix_w"], dq.view(n * C, W2).t(), h1.reshape(n * C, W), out=grads["mix_w"])
    dh1 = torch.mm(dq.view(n * C, W2), mix_w, out=bufs[1][:n].view(n * C, W)).view(n, C, W)
    d_mean = torch.mm(d_c2, pool_w).mul_(1.0 / C)  # d(mean h1), added before the relu
    if fused:
        color_kernels.film_backward(dh1, d_mean, h1, None if g is None else pre[sl], None if g is None else g[sl],
                                    grads["c1"][sl], None if grads["g"] is None else grads["g"][sl])
    else:
        torch.sum(relu_grad_(dh1.add_(d_mean.unsqueeze(1)), h1), dim=1, out=grads["c1"][sl])
    if g is not None and not fused:
        if grads["g"] is not None:  # dq is spent: its buffer holds the product when the widths agree
            prod = torch.mul(dh1, pre[sl], out=bufs[0][:n]) if W2 == W else dh1 * pre[sl]
            torch.sum(prod, dim=1, out=grads["g"][sl])
        dh1.mul_(g[sl].unsqueeze(1))
    d_pre = dh1.view(n * C, W)
    torch.addmm(grads["color_w"], xc[sl].reshape(n * C, -1).t(), d_pre, out=grads["color_w"])  # transposed
    if grads["xc"] is not None:  # as d_xc^T = color_w^T d_pre^T (the faster orientation), then transposed
        F_ = color_w.shape[1]
        xt = torch.mm(color_w.t(), d_pre.t(), out=bufs[2][: F_ * n * C].view(F_, n * C))
        grads["xc"][sl].view(n * C, F_).copy_(xt.t())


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

    def forward(self, obs: torch.Tensor | None, slot_z: torch.Tensor, status: tuple | None = None):
        """obs (..., D), slot_z (..., S * k) -> fit (..., C, heads), pooled (..., width).
        ``status``: ``slot_status(obs, ...)`` or ``slot_inputs(slot_status(obs, ...))`` computed already
        (then obs is not read)."""
        if status is None:
            status = slot_status(obs, self.status_index, self.accept_index, self.refused_index)
        if len(status) == 5:
            status = slot_inputs(status)
        u, accepts_t, open_, closed = status
        lead = u.shape[:-2]
        if slot_z.shape[:-1] != lead:  # e.g. one z per task for (tasks, batch) rows
            slot_z = broadcast_latent(slot_z, u[..., 0, :])
        z = slot_z.reshape(-1, self.n_slots, self.slot_latent_dim)
        args = (u.reshape(-1, *u.shape[-2:]), z, accepts_t.reshape(-1, *accepts_t.shape[-2:]),
                open_.reshape(-1, self.n_slots, 1), closed.reshape(-1, self.n_slots, 1),
                self.embed.weight, self.embed.bias, self.score.weight, self.score.bias)
        if slot_kernels.usable(args[0], z, args[2], self.embed.weight, self.score.weight):
            fit, pooled = slot_kernels.attend(*args)  # the same formula in C (float32 rounding apart)
        elif torch.is_grad_enabled() and any(t.requires_grad for t in args):
            fit, pooled = SlotAttend.apply(*args)
        else:
            fit, pooled = slot_attend_forward(*args)[0]
        return fit.view(*lead, *fit.shape[1:]), pooled.view(*lead, pooled.shape[-1])


def slot_inputs(status: tuple) -> tuple:
    """What `SlotAttention` reads of ``slot_status(...)``, shared by every net over the same observation:
    per-slot inputs [status, started, ruled out] (..., S, 6), accepts as (..., S, C), open (..., S, 1) and
    its complement as bool."""
    status, accepts, open_, started, ruled_out = status
    return torch.cat([status, started, ruled_out], dim=-1), accepts.contiguous(), open_, open_ == 0


def slot_attend_forward(u, z, accepts, open_, closed, embed_w, embed_b, score_w, score_b):
    """SlotAttention's formula on rows R: u (R, S, 6), z (R, S, k), accepts (R, S, C), open_/closed (R, S, 1)
    -> ((fit (R, C, H), pooled (R, W)), saved (e, p, w_mean)).

        e = relu(E [u, z] + b)      logits = score(e), -1e9 where closed     p = softmax over slots
        w = p * open                fit_c = sum_s accepts_sc w_s              pooled = sum_s mean_h(w_s) e_s
    """
    R, S, n_u = u.shape
    e = torch.addmm(embed_b, u.reshape(R * S, n_u), embed_w[:, :n_u].t())
    e = torch.addmm(e, z.reshape(R * S, -1), embed_w[:, n_u:].t(), out=e).relu_()  # = E [u, z] + b: same FLOPs
    logits = torch.addmm(score_b, e, score_w.t()).view(R, S, -1).masked_fill_(closed, -1e9)
    p = torch.softmax(logits, dim=1)
    C, H, W = accepts.shape[-1], p.shape[-1], e.shape[-1]
    if color_kernels.slot_usable(S, C, H, W, p, open_, accepts, e):  # one C pass: the ops below, bit for bit
        fit, w_mean, pooled = e.new_empty(R, C, H), e.new_empty(R, S, 1), e.new_empty(R, W)
        color_kernels.slot_pool(p, open_, accepts, e, fit, w_mean, pooled)
        return (fit, pooled), (e, p, w_mean)
    w = p * open_
    fit = (accepts.unsqueeze(-1) * w.unsqueeze(-2)).sum(dim=1)  # (R, C, H)
    w_mean = w.mean(dim=-1, keepdim=True)
    pooled = (w_mean * e.view(R, S, -1)).sum(dim=1)
    return (fit, pooled), (e, p, w_mean)


class SlotAttend(torch.autograd.Function):
    """`slot_attend_forward` with its backward written out (autograd's took about three times the ops)."""

    @staticmethod
    def forward(ctx, u, z, accepts, open_, closed, embed_w, embed_b, score_w, score_b):
        (fit, pooled), (e, p, w_mean) = slot_attend_forward(u, z, accepts, open_, closed, embed_w, embed_b,
                                                            score_w, score_b)
        ctx.save_for_backward(u, z, accepts, open_, e, p, w_mean, embed_w, score_w)
        return fit, pooled

    @staticmethod
    def backward(ctx, d_fit, d_pooled):
        u, z, accepts, open_, e, p, w_mean, embed_w, score_w = ctx.saved_tensors
        R, S, n_u = u.shape
        H, W = score_w.shape
        e3 = e.view(R, S, W)
        d_pooled = e.new_zeros(R, W) if d_pooled is None else d_pooled.contiguous()
        fused = color_kernels.slot_usable(S, accepts.shape[-1], H, W, w_mean, d_pooled, e)
        if fused:  # both products of d_pooled in one C pass (the torch sum below keeps its order)
            d_e, prod = e.new_empty(R * S, W), e.new_empty(R, S, W)
            color_kernels.slot_pooled_products(w_mean, d_pooled, e3, d_e.view(R, S, W), prod)
        else:
            d_e, prod = (w_mean * d_pooled.unsqueeze(1)).view(R * S, W), e3 * d_pooled.unsqueeze(1)
        d_w = prod.sum(dim=-1, keepdim=True).mul_(1.0 / H)  # (R, S, 1), via the mean
        if d_fit is not None:
            d_fit = d_fit.contiguous()
            if color_kernels.slot_usable(S, accepts.shape[-1], H, W, accepts, d_fit):
                prod = color_kernels.slot_fit_product(accepts, d_fit, e.new_empty(R, S, *d_fit.shape[1:]))
            else:
                prod = accepts.unsqueeze(-1) * d_fit.unsqueeze(1)
            d_w = d_w + prod.sum(dim=2)  # (R, S, H)
        else:
            d_w = d_w.expand(R, S, H)
        d_logits = torch.ops.aten._softmax_backward_data(d_w * open_, p, 1, p.dtype).view(R * S, H)
        torch.addmm(d_e, d_logits, score_w, out=d_e)
        relu_grad_(d_e, e)
        d_score_w, d_score_b = torch.mm(d_logits.t(), e), d_logits.sum(dim=0)
        z2 = z.reshape(R * S, -1)
        d_embed_w = torch.cat([torch.mm(d_e.t(), u.reshape(R * S, n_u)), torch.mm(d_e.t(), z2)], dim=1)
        d_z = torch.mm(d_e, embed_w[:, n_u:]).view_as(z) if ctx.needs_input_grad[1] else None
        return None, d_z, None, None, None, d_embed_w, d_e.sum(dim=0), d_score_w, d_score_b


def slot_status(obs: torch.Tensor, status_index, accept_index, refused_index):
    """Per sub-goal slot, from the observation: status (..., S, 4), accepts (..., S, C) 0/1, and
    (..., S, 1) flags open (present, not done), started (open, partly built), ruled out (accepts
    a color h2 refused since its last sub-goal was finished)."""
    status = take_features(obs, status_index)
    accepts = (take_features(obs, accept_index) > 0).to(obs.dtype)
    open_ = status[..., 0:1] * (1.0 - status[..., 1:2])
    started = open_ * (status[..., 2:3] > 0).to(obs.dtype)
    refused = take_features(obs, refused_index).unsqueeze(-2)  # (..., 1, C)
    ruled_out = (accepts * refused).amax(dim=-1, keepdim=True)
    return status, accepts, open_, started, ruled_out
