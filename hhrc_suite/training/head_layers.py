"""The per-row terms of a `networks.ColorEquivariantNet`'s first layer as one autograd Function:

    g = 1 + G s   (FiLM gains; without FiLM no g)        c1 = B s + b * g   (c1 = B s + b without FiLM)

for the shared inputs s (rows, S) of each row. Autograd ran this as two linear layers, an add and an addcmul
(six nodes and their views); here the backward is written out, with its products in the orientation that MKL runs
fastest at these shapes on the CPU (the weights' gradients as s^T d, the input's as W^T d^T, each transposed back:
75 us against 100 us for 1024 x 64 x 61 here). Same math and products (the FLOP count is unchanged), other float
bits than autograd's products.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


class FirstLayerTerms(torch.autograd.Function):
    """(shared (..., S), B (W, S), G (W, S) or None, b (W,)) -> (g or None, c1), each (..., W)."""

    @staticmethod
    def forward(ctx, shared, glob_w, gain_w, bias):
        glob = F.linear(shared, glob_w)
        if gain_w is None:
            g, c1 = None, glob + bias
        else:
            g = 1.0 + F.linear(shared, gain_w)
            c1 = torch.addcmul(glob, g, bias)
        ctx.save_for_backward(shared, glob_w, gain_w, g, bias)
        return g, c1

    @staticmethod
    def backward(ctx, d_g, d_c1):
        shared, glob_w, gain_w, g, bias = ctx.saved_tensors
        W, S = glob_w.shape
        s2 = shared.reshape(-1, S)
        d_c1 = s2.new_zeros(s2.shape[0], W) if d_c1 is None else d_c1.reshape(-1, W)
        d_glob_w = torch.mm(s2.t(), d_c1).t()
        d_shared_t = torch.mm(glob_w.t(), d_c1.t())  # (S, rows)
        d_gain_w = None
        if gain_w is None:
            d_bias = d_c1.sum(dim=0)
        else:
            d_gain = d_c1 * bias if d_g is None else torch.addcmul(d_g.reshape(-1, W), d_c1, bias)
            d_bias = (d_c1 * g.reshape(-1, W)).sum(dim=0)
            d_gain_w = torch.mm(s2.t(), d_gain).t()
            torch.addmm(d_shared_t, gain_w.t(), d_gain.t(), out=d_shared_t)
        d_shared = d_shared_t.t().reshape(shared.shape) if ctx.needs_input_grad[0] else None
        return d_shared, d_glob_w, d_gain_w, d_bias


def first_layer_terms(shared, glob_w, gain_w, bias):
    """(g, c1) of `FirstLayerTerms`, through it where a gradient is wanted, else the plain ops."""
    if torch.is_grad_enabled() and any(t is not None and t.requires_grad for t in (shared, glob_w, gain_w, bias)):
        return FirstLayerTerms.apply(shared, glob_w, gain_w, bias)
    glob = F.linear(shared, glob_w)
    if gain_w is None:
        return None, glob + bias
    g = 1.0 + F.linear(shared, gain_w)
    return g, torch.addcmul(glob, g, bias)
