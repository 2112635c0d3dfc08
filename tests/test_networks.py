"""The color-equivariant head: permuting the colors of an observation permutes its outputs."""

import numpy as np
import pytest
import torch

from hhrc_suite.tasks import observation as ob
from hhrc_suite.training.networks import ColorEquivariantNet, SlotAttention


def permute_colors(obs: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """The observation of the same state with color c renamed perm[c]."""
    out = obs.copy()
    index = ob.color_feature_index()
    for c in range(ob.MAX_COLORS):
        out[..., index[perm[c]]] = obs[..., index[c]]
    return out


@pytest.mark.parametrize("film", [False, True])
def test_equivariant_under_color_permutations(film):
    torch.manual_seed(0)
    net = ColorEquivariantNet(ob.OBS_DIM, 3, ob.color_feature_index(), ob.global_feature_index(), (16, 16), film=film)
    if film:  # zero-initialised gains would make this the additive net
        torch.nn.init.normal_(net.gain.weight)
    rng = np.random.default_rng(0)
    obs = rng.random((5, ob.OBS_DIM)).astype(np.float32)
    z = rng.standard_normal((5, 3)).astype(np.float32)
    perm = rng.permutation(ob.MAX_COLORS)
    x = torch.as_tensor(np.concatenate([obs, z], axis=1))
    xp = torch.as_tensor(np.concatenate([permute_colors(obs, perm), z], axis=1))
    out, out_p = net(x), net(xp)
    assert out.shape == (5, ob.MAX_COLORS)
    torch.testing.assert_close(out_p[:, perm], out)
    # and it is not trivially constant across colors
    assert out.std(dim=1).min() > 0


def test_index_sets_cover_the_observation_once():
    used = np.concatenate([ob.color_feature_index().ravel(), ob.global_feature_index()])
    assert len(used) == len(set(used.tolist()))
    assert set(used.tolist()) == set(range(ob.OBS_DIM))


# ---- slot attention (the slot-structured latent's reader) ----------------------------------------
def slot_attention(k=2, seed=0):
    torch.manual_seed(seed)
    return SlotAttention(ob.slot_status_index(), ob.slot_accept_index(), list(range(ob.REFUSED.start, ob.REFUSED.stop)), k)


def permute_slots(obs: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """The observation with sub-goal slot s moved to slot perm[s]."""
    out = obs.copy()
    for s in range(ob.MAX_SUBGOALS):
        src = slice(ob.SLOTS.start + s * ob.SLOT_FEATURES, ob.SLOTS.start + (s + 1) * ob.SLOT_FEATURES)
        dst = slice(ob.SLOTS.start + perm[s] * ob.SLOT_FEATURES, ob.SLOTS.start + (perm[s] + 1) * ob.SLOT_FEATURES)
        out[..., dst] = obs[..., src]
    return out


def random_slot_obs(rng, n):
    obs = rng.random((n, ob.OBS_DIM)).astype(np.float32)
    status = ob.slot_status_index()
    obs[:, status[:, 0]] = 1.0  # present
    obs[:, status[:, 1]] = (rng.random((n, ob.MAX_SUBGOALS)) < 0.3).astype(np.float32)  # done
    obs[:, ob.slot_accept_index()] *= rng.random((n, ob.MAX_SUBGOALS, ob.MAX_COLORS)) < 0.4
    obs[:, ob.REFUSED] = (rng.random((n, ob.MAX_COLORS)) < 0.2).astype(np.float32)
    return obs


def test_slot_attention_is_invariant_under_slot_permutations():
    k = 2
    net = slot_attention(k)
    rng = np.random.default_rng(1)
    obs = random_slot_obs(rng, 6)
    z = rng.standard_normal((6, ob.MAX_SUBGOALS, k)).astype(np.float32)
    perm = np.array([2, 0, 3, 1])
    zp = np.empty_like(z)
    zp[:, perm] = z
    fit, pooled = net(torch.as_tensor(obs), torch.as_tensor(z.reshape(6, -1)))
    fit_p, pooled_p = net(torch.as_tensor(permute_slots(obs, perm)), torch.as_tensor(zp.reshape(6, -1)))
    torch.testing.assert_close(fit_p, fit)
    torch.testing.assert_close(pooled_p, pooled)
    # the slot latents matter: another z moves the prediction
    fit_other, _ = net(torch.as_tensor(obs), torch.as_tensor(rng.standard_normal((6, ob.MAX_SUBGOALS * k)).astype(np.float32)))
    assert not torch.allclose(fit_other, fit)


def test_slot_attention_weighs_open_slots_only():
    """Weights sum to one over the open slots: with one open slot, each color's predicted fit is
    whether that slot accepts it; with none open, nothing fits."""
    net = slot_attention()
    rng = np.random.default_rng(2)
    obs = random_slot_obs(rng, 4)
    status = ob.slot_status_index()
    obs[:, status[:, 1]] = 1.0
    obs[:3, status[2, 1]] = 0.0  # rows 0-2: only slot 2 open; row 3: all done
    z = torch.as_tensor(rng.standard_normal((4, ob.MAX_SUBGOALS * 2)).astype(np.float32))
    fit, _ = net(torch.as_tensor(obs), z)
    accepts = torch.as_tensor(obs[:3][:, ob.slot_accept_index()[2]] > 0).float()
    for head in range(net.heads):
        torch.testing.assert_close(fit[:3, :, head], accepts)
    assert fit[3].abs().max() == 0


def test_color_equivariant_net_with_slots_stays_color_equivariant():
    torch.manual_seed(0)
    k = 2
    slots = slot_attention(k)
    latent = 3 + slots.latent_size
    net = ColorEquivariantNet(ob.OBS_DIM, latent, ob.color_feature_index(), ob.global_feature_index(), (16,),
                              film=True, slots=slots)
    torch.nn.init.normal_(net.gain.weight)
    rng = np.random.default_rng(3)
    obs = random_slot_obs(rng, 5)
    z = rng.standard_normal((5, latent)).astype(np.float32)
    perm = rng.permutation(ob.MAX_COLORS)
    out = net(torch.as_tensor(np.concatenate([obs, z], 1)))
    out_p = net(torch.as_tensor(np.concatenate([permute_colors(obs, perm), z], 1)))
    torch.testing.assert_close(out_p[:, perm], out)


def test_color_equivariant_widths_are_used_or_refused():
    """One width serves both layers, two set each; more would be ignored, so they are refused."""
    args = (ob.OBS_DIM, 0, ob.color_feature_index(), ob.global_feature_index())
    net = ColorEquivariantNet(*args, (24, 12))
    assert net.color_in.out_features == 24 and net.mix.out_features == 12 and net.out.in_features == 12
    same = ColorEquivariantNet(*args, (16,))
    assert same.color_in.out_features == same.mix.out_features == 16
    for bad in ((), (8, 8, 8), (0,)):
        with pytest.raises(ValueError, match="hidden_sizes"):
            ColorEquivariantNet(*args, bad)
    from hhrc_suite.training.config import ConfigError, PearlConfig

    with pytest.raises(ConfigError, match="pearl.hidden_sizes"):
        PearlConfig(architecture="color_equivariant", hidden_sizes=(8, 8, 8))
    PearlConfig(architecture="mlp", hidden_sizes=(8, 8, 8))  # an MLP takes any depth


# ---- the fused color layers against the formula they implement -----------------------------------
def reference_color_net(net: ColorEquivariantNet, x: torch.Tensor) -> torch.Tensor:
    """ColorEquivariantNet's formula in plain autograd ops (its docstring), for the fused version to match."""
    obs, latent = x[..., : net.obs_dim].detach(), x[..., net.obs_dim :]
    color_x = obs[..., net.color_index]
    shared = [obs[..., net.global_index], latent[..., : net.flat_latent]]
    if net.slots is not None:
        fit, pooled = net.slots(obs, latent[..., net.flat_latent :])
        color_x = torch.cat([color_x, fit], dim=-1)
        shared.append(pooled)
    shared = torch.cat(shared, dim=-1)
    per_color = net.color_in(color_x)
    if net.gain is not None:
        per_color = per_color * (1.0 + net.gain(shared).unsqueeze(-2))
    h = torch.relu(per_color + net.global_in(shared).unsqueeze(-2))
    h = torch.relu(net.mix(h) + net.pool(h.mean(dim=-2)).unsqueeze(-2))
    out = net.out(h).squeeze(-1)
    if net.extra_out is not None:
        out = torch.cat([out, net.extra_out(h.mean(dim=-2))], dim=-1)
    return out


def color_net_and_meta_batch(film, use_slots, widths, extra, seeds, tasks, batch):
    """A ColorEquivariantNet (torch seed seeds[0]) and its input as PEARL's meta-batch: rows (tasks, batch)
    with one latent z per task (numpy seed seeds[1]); plus random weights of its outputs for a scalar loss."""
    torch.manual_seed(seeds[0])
    slots = slot_attention(2) if use_slots else None
    latent = 3 + (slots.latent_size if slots is not None else 0)
    net = ColorEquivariantNet(ob.OBS_DIM, latent, ob.color_feature_index(), ob.global_feature_index(), widths,
                              film=film, slots=slots, extra_actions=extra)
    if film:
        torch.nn.init.normal_(net.gain.weight, std=0.3)
    rng = np.random.default_rng(seeds[1])
    obs = torch.as_tensor(random_slot_obs(rng, tasks * batch))
    z = torch.as_tensor(rng.standard_normal((tasks, latent)).astype(np.float32)).requires_grad_(True)
    x = torch.cat([obs.view(tasks, batch, -1), z.unsqueeze(1).expand(tasks, batch, latent)], dim=-1)
    return net, x, z, torch.randn(tasks, batch, ob.MAX_COLORS + extra)


@pytest.mark.parametrize("film, use_slots, widths, extra", [(True, True, (16,), 1), (False, False, (12, 8), 0),
                                                            (True, False, (8, 12), 2)])
@pytest.mark.parametrize("chunk_bytes", [None, 1500])  # 1500: chunks of 2 or 3 rows (14 = 4 x 3 + 2)
def test_fused_color_layers_match_the_formula_and_its_gradients(film, use_slots, widths, extra, chunk_bytes,
                                                                monkeypatch):
    from hhrc_suite.training import networks

    if chunk_bytes is not None:
        monkeypatch.setattr(networks, "CHUNK_BYTES", chunk_bytes)
        assert len(networks.row_chunks(14, ob.MAX_COLORS * max(widths))) >= 3
    net, x, z, weights = color_net_and_meta_batch(film, use_slots, widths, extra, seeds=(1, 4), tasks=2, batch=7)
    params = [p for p in net.parameters() if p.requires_grad]
    want = reference_color_net(net, x)
    want_grads = torch.autograd.grad((want * weights).sum(), [z, *params], allow_unused=True)
    got = net(x)
    got_grads = torch.autograd.grad((got * weights).sum(), [z, *params], allow_unused=True)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    for (name, _), g, w in zip([("z", None), *net.named_parameters()], got_grads, want_grads):
        if w is None:
            assert g is None or g.abs().max() == 0, name
        else:
            torch.testing.assert_close(g, w, rtol=1e-4, atol=1e-5, msg=lambda m: f"{name}: {m}")
    with torch.no_grad():  # the forward-only path (in place) gives the same values
        torch.testing.assert_close(net(x), got, rtol=0, atol=0)


def same_bits(a: torch.Tensor, b: torch.Tensor) -> bool:
    """Equal values, NaNs in the same places and zeros of the same sign."""
    return (a.shape == b.shape and torch.equal(torch.signbit(a), torch.signbit(b))
            and torch.equal(torch.nan_to_num(a, nan=7.0), torch.nan_to_num(b, nan=7.0)))


def needs_color_kernels():
    from hhrc_suite.training import color_kernels

    if not color_kernels.available():
        pytest.skip("no C compiler here: the color layers run on the torch ops alone")
    return color_kernels


@pytest.mark.parametrize("film, use_slots, widths, extra", [(True, True, (64,), 1), (False, False, (32, 64), 0),
                                                            (True, False, (64, 32), 2), (True, False, (12, 8), 0)])
@pytest.mark.parametrize("chunk_bytes", [None, 20000])  # 20000: chunks of 9 or 19 rows
def test_color_kernels_give_the_torch_ops_bits_values_and_gradients(film, use_slots, widths, extra, chunk_bytes,
                                                                    monkeypatch):
    """The C passes replace the torch ops of the same computation: outputs and every gradient, bit for bit
    (a run must not depend on whether the machine has a compiler). Widths that are not a multiple of
    color_kernels.WIDTH_MULTIPLE keep the torch ops: there every run is the torch path. Three runs: the chunk
    loops whole in C (their matmuls through torch's sgemm_), the loops in Python around the C passes, the torch ops."""
    from hhrc_suite.training import networks

    color_kernels = needs_color_kernels()
    if chunk_bytes is not None:
        monkeypatch.setattr(networks, "CHUNK_BYTES", chunk_bytes)
    net, x, z, weights = color_net_and_meta_batch(film, use_slots, widths, extra, seeds=(2, 6), tasks=3, batch=40)
    params = [z, *net.parameters()]
    runs = []
    for loops, enabled in ((True, True), (False, True), (False, False)):
        monkeypatch.setattr(color_kernels, "LOOPS", loops)
        monkeypatch.setattr(color_kernels, "ENABLED", enabled)
        out = net(x)
        grads = torch.autograd.grad((out * weights).sum(), params, allow_unused=True)
        with torch.no_grad():
            runs.append((out, net(x), grads))
    out_c, nograd_c, grads_c = runs[0]
    assert same_bits(out_c, nograd_c)
    for out_t, nograd_t, grads_t in runs[1:]:
        assert same_bits(out_c, out_t) and same_bits(nograd_c, nograd_t)
        for name, gc, gt in zip(["z", *(n for n, _ in net.named_parameters())], grads_c, grads_t):
            assert (gc is None) == (gt is None), name
            assert gc is None or same_bits(gc, gt), name


def test_c_loops_self_check_passes_here_and_falls_back_when_the_bits_differ(monkeypatch):
    """networks.c_loops_agree compares the C loops with the Python loop once per process; a C loop that differs
    in one bit (simulated) turns the C loops off, with a warning, and the Python loop's result is returned."""
    from hhrc_suite.training import networks

    color_kernels = needs_color_kernels()
    monkeypatch.setattr(color_kernels, "LOOPS", True)
    monkeypatch.setattr(networks, "_loops_agree", None)
    assert networks.c_loops_agree()
    real = color_kernels.color_forward

    def off_by_one_ulp(*args, **kwargs):
        real(*args, **kwargs)
        out = args[9]
        out.view(torch.int32)[0, 0] += 1

    monkeypatch.setattr(color_kernels, "color_forward", off_by_one_ulp)
    monkeypatch.setattr(networks, "_loops_agree", None)
    with pytest.warns(RuntimeWarning, match="C loops"):
        assert not networks.c_loops_agree()
    net, x, _, _ = color_net_and_meta_batch(True, False, (64,), 1, seeds=(2, 6), tasks=2, batch=5)
    with torch.no_grad():
        got = net(x)
        monkeypatch.setattr(color_kernels, "LOOPS", False)
        assert same_bits(got, net(x))


@pytest.mark.parametrize("film, widths", [(True, (64,)), (False, (32, 64))])
def test_color_loops_in_c_run_the_matmuls_the_flop_counter_counts(film, widths, monkeypatch):
    """The C chunk loops run the same products as the Python loop: their FLOPs (color_kernels.gemm_flops) equal
    what torch.utils.flop_counter counts for the Python loop (which runs under the counter), forward alone and
    forward + backward (the backward's pool-weight product stays a torch op outside the loop)."""
    from torch.utils.flop_counter import FlopCounterMode

    from hhrc_suite.training import networks

    color_kernels = needs_color_kernels()
    monkeypatch.setattr(color_kernels, "LOOPS", True)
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
                want_out = run(grad)
            counted = counter.get_total_flops()
            before = color_kernels.gemm_flops()
            got_out = run(grad)
            in_c = color_kernels.gemm_flops() - before
        pool_grad = 2 * R * W2 * W if grad else 0
        assert in_c > 0 and in_c + pool_grad == counted
        assert same_bits(got_out, want_out)


def test_color_kernels_keep_signed_zeros_and_nans_as_the_torch_ops():
    """Each C pass against the ATen ops it replaces on inputs with +0, -0 and NaN."""
    color_kernels = needs_color_kernels()
    rng = np.random.default_rng(7)
    R, C, W = 6, 8, 64

    def tensor(*shape):
        t = torch.as_tensor(rng.standard_normal(shape).astype(np.float32))
        flat = t.view(-1)
        flat[rng.choice(flat.numel(), flat.numel() // 4, replace=False)] = 0.0
        flat[rng.choice(flat.numel(), flat.numel() // 4, replace=False)] = -0.0
        flat[rng.choice(flat.numel(), 2, replace=False)] = float("nan")
        return t

    pre, g, c1 = tensor(R, C, W), tensor(R, W), tensor(R, W)
    for gain in (g, None):
        want = pre + c1.unsqueeze(1) if gain is None else torch.addcmul(c1.unsqueeze(1), pre, gain.unsqueeze(1))
        want_m = torch.sum(want.relu_(), dim=1).mul_(1.0 / C)
        h, m = torch.empty(R, C, W), torch.empty(R, W)
        color_kernels.film_relu_mean(pre, gain, c1, h, m)
        assert same_bits(h, want) and same_bits(m, want_m)
    d_out, w, dm, act = tensor(R, C), tensor(1, W), tensor(R, W), tensor(R, C, W)
    want = torch.addcmul(dm.unsqueeze(1), d_out.unsqueeze(-1), w.view(1, 1, W))
    want = torch.ops.aten.threshold_backward(want, act, 0.0)
    dq, dsum = torch.empty(R, C, W), torch.empty(R, W)
    color_kernels.relu_grad_sum(d_out, w, dm, act, dq, dsum)
    assert same_bits(dq, want) and same_bits(dsum, torch.sum(want, dim=1))
    dh, p = tensor(R, C, W), tensor(R, W)
    t = torch.ops.aten.threshold_backward(dh + p.unsqueeze(1), act, 0.0)
    dc, dg = torch.empty(R, W), torch.empty(R, W)
    got = dh.clone()
    color_kernels.film_backward(got, p, act, pre, g, dc, dg)
    assert same_bits(dc, torch.sum(t, dim=1)) and same_bits(dg, torch.sum(t * pre, dim=1))
    assert same_bits(got, t * g.unsqueeze(1))


def test_slot_kernels_keep_signed_zeros_and_nans_as_the_torch_ops():
    """Slot attention's C passes against the ATen ops they replace, on inputs with +0, -0 and NaN."""
    color_kernels = needs_color_kernels()
    rng = np.random.default_rng(8)
    R, S, C, W = 5, 4, 8, 32

    def tensor(*shape):
        t = torch.as_tensor(rng.standard_normal(shape).astype(np.float32))
        flat = t.view(-1)
        flat[rng.choice(flat.numel(), flat.numel() // 4, replace=False)] = -0.0
        flat[rng.choice(flat.numel(), 2, replace=False)] = float("nan")
        return t

    p, open_, e, accepts = tensor(R, S, 2), tensor(R, S, 1), tensor(R, S, W), (tensor(R, S, C) > 0).float()
    w = p * open_
    want = ((accepts.unsqueeze(-1) * w.unsqueeze(-2)).sum(dim=1), w.mean(dim=-1, keepdim=True))
    want += ((want[1] * e).sum(dim=1),)
    fit, w_mean, pooled = torch.empty(R, C, 2), torch.empty(R, S, 1), torch.empty(R, W)
    color_kernels.slot_pool(p, open_, accepts, e, fit, w_mean, pooled)
    assert all(same_bits(g, w) for g, w in zip((fit, w_mean, pooled), want))
    d_fit, d_pooled = tensor(R, C, 2), tensor(R, W)
    got = color_kernels.slot_fit_product(accepts, d_fit, torch.empty(R, S, C, 2))
    assert same_bits(got, accepts.unsqueeze(-1) * d_fit.unsqueeze(1))
    d_e, q = torch.empty(R, S, W), torch.empty(R, S, W)
    color_kernels.slot_pooled_products(w_mean, d_pooled, e, d_e, q)
    assert same_bits(d_e, w_mean * d_pooled.unsqueeze(1)) and same_bits(q, e * d_pooled.unsqueeze(1))


def reference_slot_attention(net: SlotAttention, obs: torch.Tensor, slot_z: torch.Tensor):
    """SlotAttention's formula in plain autograd ops (the code it replaced), for the fused version to match."""
    from hhrc_suite.training.networks import slot_status

    status, accepts, open_, started, ruled_out = slot_status(obs, net.status_index, net.accept_index,
                                                             net.refused_index)
    z = slot_z.reshape(*slot_z.shape[:-1], net.n_slots, net.slot_latent_dim)
    e = torch.relu(net.embed(torch.cat([status, started, ruled_out, z], dim=-1)))
    logits = net.score(e).masked_fill(open_ == 0, -1e9)
    w = torch.softmax(logits, dim=-2) * open_
    fit = (accepts.unsqueeze(-1) * w.unsqueeze(-2)).sum(dim=-3)
    pooled = (w.mean(dim=-1, keepdim=True) * e).sum(dim=-2)
    return fit, pooled


def test_fused_slot_attention_matches_the_formula_and_its_gradients():
    net = slot_attention(2, seed=3)
    rng = np.random.default_rng(5)
    obs = random_slot_obs(rng, 3 * 5)
    obs[:2, ob.slot_status_index()[:, 1]] = 1.0  # rows with no open slot
    obs = torch.as_tensor(obs).view(3, 5, -1)
    z = torch.as_tensor(rng.standard_normal((3, 1, net.latent_size)).astype(np.float32)).requires_grad_(True)
    zz = z.expand(3, 5, net.latent_size)  # one latent per task, as PEARL's meta-batch
    wf, wp = torch.randn(3, 5, ob.MAX_COLORS, net.heads), torch.randn(3, 5, net.width)
    params = list(net.parameters())
    want = reference_slot_attention(net, obs, zz)
    want_grads = torch.autograd.grad((want[0] * wf).sum() + (want[1] * wp).sum(), [z, *params])
    got = net(obs, zz)
    got_grads = torch.autograd.grad((got[0] * wf).sum() + (got[1] * wp).sum(), [z, *params])
    for g, w in zip(got, want):
        torch.testing.assert_close(g, w, rtol=1e-5, atol=1e-6)
    for name, g, w in zip(["z", *(n for n, _ in net.named_parameters())], got_grads, want_grads):
        torch.testing.assert_close(g, w, rtol=1e-4, atol=1e-5, msg=lambda m: f"{name}: {m}")
    with torch.no_grad():
        torch.testing.assert_close(net(obs, zz)[0], got[0], rtol=0, atol=0)


def needs_slot_kernel():
    from hhrc_suite.training import slot_kernels

    if not slot_kernels.available():
        pytest.skip("no C compiler here: the slot attention runs as torch ops")
    return slot_kernels


@pytest.mark.parametrize("k, seed", [(2, 3), (3, 8)])
def test_slot_attention_in_c_matches_the_torch_ops_within_float32_rounding(k, seed, monkeypatch):
    """slot_kernels (the default where built) against the torch ops (`SlotAttend`, HHRC_SLOT_KERNEL=0): outputs and
    every gradient within float32 tolerance (sums in another order: other bits), rows with no open slot included;
    with and without a gradient the same C forward, bit for bit."""
    slot_kernels = needs_slot_kernel()
    net = slot_attention(k, seed=seed)
    rng = np.random.default_rng(seed)
    obs = random_slot_obs(rng, 4 * 64)
    obs[:3, ob.slot_status_index()[:, 1]] = 1.0
    obs = torch.as_tensor(obs).view(4, 64, -1)
    z = torch.as_tensor(rng.standard_normal((4, 1, net.latent_size)).astype(np.float32)).requires_grad_(True)
    zz = z.expand(4, 64, net.latent_size)
    wf, wp = torch.randn(4, 64, ob.MAX_COLORS, net.heads), torch.randn(4, 64, net.width)
    runs = {}
    for on in (False, True):
        monkeypatch.setattr(slot_kernels, "ENABLED", on)
        fit, pooled = net(obs, zz)
        grads = torch.autograd.grad((fit * wf).sum() + (pooled * wp).sum(), [z, *net.parameters()])
        with torch.no_grad():
            runs[on] = (fit, pooled, net(obs, zz), grads)
    (fit_t, pooled_t, _, grads_t), (fit_c, pooled_c, nograd_c, grads_c) = runs[False], runs[True]
    assert same_bits(nograd_c[0], fit_c) and same_bits(nograd_c[1], pooled_c)
    assert not same_bits(grads_c[1], grads_t[1])  # the C loops did run
    torch.testing.assert_close(fit_c, fit_t, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(pooled_c, pooled_t, rtol=1e-5, atol=1e-6)
    named = dict(zip(["z", *(n for n, _ in net.named_parameters())], zip(grads_c, grads_t)))
    for name, (gc, gt) in named.items():
        # the score bias's exact gradient is 0 (a softmax is shift-invariant): float noise on both paths, on the
        # scale of the terms that cancel (the score weight's gradient)
        scale = named["score.weight"][1] if name == "score.bias" else gt
        atol = 1e-5 * float(scale.abs().max()) + 1e-6
        torch.testing.assert_close(gc, gt, rtol=1e-4, atol=atol, msg=lambda m: f"{name}: {m}")


def test_slot_attention_in_c_leaves_the_flop_counter_the_torch_ops():
    """Under FlopCounterMode the torch ops run (the counter sees every product); the C loops run the same ones."""
    from torch.utils.flop_counter import FlopCounterMode

    slot_kernels = needs_slot_kernel()
    net = slot_attention(2, seed=1)
    obs = torch.as_tensor(random_slot_obs(np.random.default_rng(1), 32))
    z = torch.randn(32, net.latent_size, requires_grad=True)
    with FlopCounterMode(display=False) as counter:
        assert not slot_kernels.usable(torch.zeros(1, 4, 6), z, z, net.embed.weight, net.score.weight)
        fit, pooled = net(obs, z)
        (fit.sum() + pooled.sum()).backward()
    assert counter.get_total_flops() > 0
    assert slot_kernels.usable(torch.zeros(1, 4, 6), z, z, net.embed.weight, net.score.weight)


def test_structured_gradient_step_with_the_slot_kernel_matches_the_torch_ops():
    """One PEARL gradient step of the structured variant from the same state (networks, optimizers, buffers,
    generators), slot attention in C and as torch ops: the losses and every parameter's gradient agree within
    float32 tolerance."""
    import copy
    import dataclasses

    from hhrc_suite.training import checkpoint
    from hhrc_suite.training.experiment import ExperimentConfig, sample_tasks
    from hhrc_suite.training.loop import seeded_trainer

    slot_kernels = needs_slot_kernel()
    cfg = ExperimentConfig(n_train_tasks=4, n_eval_train_tasks=4).with_overrides(["pearl.variant=structured"])
    pcfg = dataclasses.replace(cfg.pearl, num_grad_steps_per_iteration=1, torch_num_threads=1)
    trainer = seeded_trainer(pcfg, sample_tasks(cfg)["train"])
    trainer.train_iteration()
    state = copy.deepcopy(checkpoint.trainer_state(trainer, resume=True))
    results = {}
    for on in (False, True):
        checkpoint.restore(trainer, copy.deepcopy(state), "<memory>")
        old, slot_kernels.ENABLED = slot_kernels.ENABLED, on
        try:
            stats = {k: float(v) for k, v in trainer.gradient_step().items()}
        finally:
            slot_kernels.ENABLED = old
        # the step's gradients (the optimizers zero them before each backward, so they are left after it)
        grads = {f"{m}.{n}": p.grad.clone() for m, mod in (("sac", trainer.sac), ("encoder", trainer.encoder))
                 for n, p in mod.named_parameters() if p.grad is not None}
        results[on] = (stats, grads)
    (stats_t, grads_t), (stats_c, grads_c) = results[False], results[True]
    assert stats_t.keys() == stats_c.keys()
    for k in stats_t:
        assert stats_c[k] == pytest.approx(stats_t[k], rel=1e-4, abs=1e-5), k
    # Gradients, not the updated parameters: Adam's first step moves each by lr * g / (|g| + eps), so where the exact
    # gradient is 0 (the slot softmax's score bias) float noise moves it by up to lr either way on both paths.
    assert grads_t.keys() == grads_c.keys() and len(grads_t) > 50
    for name, gt in grads_t.items():
        atol = 1e-4 * float(gt.abs().max()) + 1e-7  # sums in another order: relative to the tensor's scale
        torch.testing.assert_close(grads_c[name], gt, rtol=1e-4, atol=atol, msg=lambda m: f"{name}: {m}")
    assert any(not torch.equal(grads_c[n], grads_t[n]) for n in grads_t)  # the C loops did run: other bits


@pytest.mark.parametrize("film", [True, False])
def test_first_layer_terms_match_the_autograd_ops(film):
    """head_layers.FirstLayerTerms (hand-written backward, products transposed) against the plain ops under autograd:
    outputs bit for bit (the same forward ops), every gradient within float32 tolerance."""
    import torch.nn.functional as F

    from hhrc_suite.training.head_layers import FirstLayerTerms

    gen = torch.Generator().manual_seed(4)
    shared = torch.randn(3, 50, 37, generator=gen)
    weights = [torch.randn(64, 37, generator=gen), torch.randn(64, 37, generator=gen) if film else None,
               torch.randn(64, generator=gen)]
    d_g, d_c1 = torch.randn(3, 50, 64, generator=gen), torch.randn(3, 50, 64, generator=gen)
    runs = []
    for fused in (True, False):
        s = shared.clone().requires_grad_(True)
        w = [None if t is None else t.clone().requires_grad_(True) for t in weights]
        if fused:
            g, c1 = FirstLayerTerms.apply(s, *w)
        else:
            glob = F.linear(s, w[0])
            g = 1.0 + F.linear(s, w[1]) if film else None
            c1 = torch.addcmul(glob, g, w[2]) if film else glob + w[2]
        loss = (c1 * d_c1).sum() + ((g * d_g).sum() if film else 0.0)
        inputs = [t for t in (s, *w) if t is not None]
        runs.append(([t for t in (g, c1) if t is not None], torch.autograd.grad(loss, inputs)))
    (out_f, grads_f), (out_a, grads_a) = runs
    assert all(same_bits(a, b) for a, b in zip(out_f, out_a))
    for gf, ga in zip(grads_f, grads_a):
        torch.testing.assert_close(gf, ga, rtol=1e-5, atol=1e-5 * float(ga.abs().max()))


def test_observation_features_in_c_give_the_torch_ops_bits():
    """slot_kernels.observation_features (one C pass) against the torch gathers and flags, bit for bit, over random
    observations (signed values, closed and open slots)."""
    slot_kernels = needs_slot_kernel()
    slots = slot_attention(2, seed=0)
    net = ColorEquivariantNet(ob.OBS_DIM, slots.latent_size, ob.color_feature_index(), ob.global_feature_index(), (32,),
                              film=True, slots=slots, extra_actions=1)
    rng = np.random.default_rng(9)
    obs = np.concatenate([random_slot_obs(rng, 40), rng.standard_normal((40, ob.OBS_DIM)).astype(np.float32)])
    obs = torch.as_tensor(obs).view(2, 40, -1)
    got = net.observation_features(obs)
    old, slot_kernels.ENABLED = slot_kernels.ENABLED, False
    try:
        want = net.observation_features(obs)
    finally:
        slot_kernels.ENABLED = old
    flat = lambda f: [f[0], f[1], *f[2]]  # noqa: E731
    for g, w in zip(flat(got), flat(want), strict=True):
        assert g.shape == w.shape and g.dtype == w.dtype
        assert torch.equal(g, w) and (g.dtype == torch.bool or same_bits(g, w))
