"""The opt-in FAST color-layer passes (color_kernels.FAST, HHRC_FAST_COLOR=1): the same math as the default path
within float32 tolerance (not the same bits), the same FLOPs, and the default path's self-check unaffected."""

import pytest
import torch
from test_networks import color_net_and_meta_batch, needs_color_kernels, same_bits

from hhrc_suite.tasks import observation as ob


@pytest.mark.parametrize("film, use_slots, widths, extra", [(True, True, (64,), 1), (False, False, (32, 64), 0),
                                                            (True, False, (64, 32), 2)])
@pytest.mark.parametrize("chunk_bytes", [None, 20000])
def test_fast_color_passes_match_the_default_outputs_and_gradients(film, use_slots, widths, extra, chunk_bytes,
                                                                   monkeypatch):
    from hhrc_suite.training import networks

    color_kernels = needs_color_kernels()
    monkeypatch.setattr(color_kernels, "LOOPS", True)
    if chunk_bytes is not None:
        monkeypatch.setattr(networks, "CHUNK_BYTES", chunk_bytes)
    net, x, z, weights = color_net_and_meta_batch(film, use_slots, widths, extra, seeds=(2, 6), tasks=3, batch=40)
    params = [z, *net.parameters()]
    runs = {}
    for fast in (False, True):
        monkeypatch.setattr(color_kernels, "FAST", fast)
        assert color_kernels.loops_usable(x) and networks.c_loops_agree()
        out = net(x)
        grads = torch.autograd.grad((out * weights).sum(), params, allow_unused=True)
        with torch.no_grad():
            runs[fast] = (out, net(x), grads)
    (out_d, nograd_d, grads_d), (out_f, nograd_f, grads_f) = runs[False], runs[True]
    assert same_bits(out_f, nograd_f)  # with and without a gradient the same FAST forward
    torch.testing.assert_close(out_f, out_d, rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(nograd_f, nograd_d, rtol=1e-5, atol=1e-5)
    names = ["z", *(n for n, _ in net.named_parameters())]
    for name, gf, gd in zip(names, grads_f, grads_d):
        assert (gf is None) == (gd is None), name
        if gf is not None:
            scale = gd.abs().max().clamp_min(1.0)
            torch.testing.assert_close(gf, gd, rtol=1e-4, atol=1e-5 * float(scale), msg=lambda m: f"{name}: {m}")
    # the opt-in path does change bits somewhere (else it would be the default's and this test would say nothing)
    assert not same_bits(out_f, out_d) or not all(a is None or same_bits(a, b) for a, b in zip(grads_f, grads_d))


@pytest.mark.parametrize("film, widths", [(True, (64,)), (False, (32, 64))])
def test_fast_color_passes_count_the_flop_counter_s_flops(film, widths, monkeypatch):
    """The folded N = 1 / M = 1 products are counted by the C loops as the sgemm_ calls they replace."""
    from torch.utils.flop_counter import FlopCounterMode

    from hhrc_suite.training import networks

    color_kernels = needs_color_kernels()
    monkeypatch.setattr(color_kernels, "LOOPS", True)
    monkeypatch.setattr(color_kernels, "FAST", True)
    torch.manual_seed(3)
    R, C, F, (W, W2) = 300, ob.MAX_COLORS, 14, (widths * 2)[:2]
    xc = torch.randn(R, C, F, requires_grad=True)
    g = (1.0 + 0.3 * torch.randn(R, W)).requires_grad_(True) if film else None
    c1 = torch.randn(R, W, requires_grad=True)
    weights = [torch.randn(W, F), torch.randn(W2, W), torch.randn(W2, W), torch.randn(W2), torch.randn(1, W2),
               torch.randn(1)]
    weights = [w.requires_grad_(True) for w in weights]

    def run(grad: bool):
        out, m2 = networks.color_layers(xc, g, c1, *weights)
        if grad:
            (out.sum() + m2.square().sum()).backward()
        return out

    for grad in (False, True):
        with torch.set_grad_enabled(grad):
            with FlopCounterMode(display=False) as counter:
                want_out = run(grad)  # under the counter: the Python loop (default bits)
            counted = counter.get_total_flops()
            before = color_kernels.gemm_flops()
            got_out = run(grad)
            in_c = color_kernels.gemm_flops() - before
        pool_grad = 2 * R * W2 * W if grad else 0
        assert in_c > 0 and in_c + pool_grad == counted
        # float32 sums of 64 products in another order: differences relative to the terms' scale, not each output's
        torch.testing.assert_close(got_out, want_out, rtol=1e-5, atol=1e-6 * float(want_out.detach().abs().max()))


def test_self_check_runs_the_default_passes_with_fast_on(monkeypatch):
    """networks.c_loops_agree compares the default C loops with Python's even when FAST is on, and leaves FAST on."""
    from hhrc_suite.training import networks

    color_kernels = needs_color_kernels()
    monkeypatch.setattr(color_kernels, "LOOPS", True)
    monkeypatch.setattr(color_kernels, "FAST", True)
    monkeypatch.setattr(networks, "_loops_agree", None)
    assert networks.c_loops_agree()
    assert color_kernels.FAST
