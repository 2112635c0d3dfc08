"""The elementwise passes of `networks.ColorLayers` as three small C loops, built once with the system's C
compiler (cached under ~/.cache/hhrc_suite/kernels, or HHRC_KERNEL_CACHE) and called through ctypes;
without a compiler (or with HHRC_COLOR_KERNELS=0, or `ENABLED = False`) the torch ops run instead.
Where torch's CPU matmuls are MKL's sgemm_ in libtorch_cpu, the chunk loops around those passes run whole in C
too (`color_forward`, `color_backward`; HHRC_COLOR_LOOPS=0 or `LOOPS = False` keeps them in Python), calling
that sgemm_ with the arguments ATen would pass (`tgemm`), so the products are the same calls with the same bits.

Each loop does, in one pass over a (rows, colors, width) tensor, what took three to five ATen passes
(FiLM, bias, ReLU, the color sum), and every float operation is the one the ATen op performs, so the
results are bitwise those of the torch path: addcmul is one fused multiply-add, ReLU is `0 > x ? 0 : x`
(it keeps -0 and NaN), threshold_backward zeroes where the activation is <= 0, and the color sums start
from +0 and add the colors in order. `tests/test_networks.py` checks the equality, bit for bit.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import warnings
from pathlib import Path

import torch

from hhrc_suite.native_build import compile_shared_library

SOURCE = r"""
#include <math.h>
static inline float relu(float x) { return 0.0f > x ? 0.0f : x; }
/* Color sums start from +0 and add the colors in order, as torch.sum; ivdep: an output may be its input,
   element for element (in place), never shifted. */

/* h = relu(g ? fma(pre, g, c1) : pre + c1); m = (sum_c h) * inv_c.  pre, h (R, C, W); g, c1, m (R, W); h may be pre. */
void film_relu_mean(const float *pre, const float *g, const float *c1, float *h, float *m,
                    long R, long C, long W, float inv_c) {
    for (long r = 0; r < R; r++) {
        const float *cr = c1 + r * W, *gr = g ? g + r * W : 0;
        float *mr = m + r * W;
        for (long w = 0; w < W; w++) mr[w] = 0.0f;
        for (long c = 0; c < C; c++) {
            const float *p = pre + (r * C + c) * W;
            float *hp = h + (r * C + c) * W;
            if (gr) {
#pragma GCC ivdep
                for (long w = 0; w < W; w++) { float v = relu(fmaf(p[w], gr[w], cr[w])); hp[w] = v; mr[w] += v; }
            } else {
#pragma GCC ivdep
                for (long w = 0; w < W; w++) { float v = relu(p[w] + cr[w]); hp[w] = v; mr[w] += v; }
            }
        }
        for (long w = 0; w < W; w++) mr[w] *= inv_c;
    }
}

/* dq = h <= 0 ? 0 : fma(d_out, w, dm); dsum = sum_c dq.  d_out (R, C); w (W); dm, dsum (R, W); h, dq (R, C, W). */
void relu_grad_sum(const float *d_out, const float *w, const float *dm, const float *h, float *dq, float *dsum,
                   long R, long C, long W) {
    for (long r = 0; r < R; r++) {
        const float *dmr = dm + r * W;
        float *sr = dsum + r * W;
        for (long k = 0; k < W; k++) sr[k] = 0.0f;
        for (long c = 0; c < C; c++) {
            const float *hp = h + (r * C + c) * W;
            float *q = dq + (r * C + c) * W, d = d_out[r * C + c];
#pragma GCC ivdep
            for (long k = 0; k < W; k++) {
                float v = hp[k] <= 0.0f ? 0.0f : fmaf(d, w[k], dmr[k]);
                q[k] = v; sr[k] += v;
            }
        }
    }
}

/* t = h <= 0 ? 0 : dh + p; dc = sum_c t; dg = sum_c t * pre (dg non-null); dh = g ? t * g : t.
   dh, h, pre (R, C, W); p, g, dc, dg (R, W). */
void film_backward(float *dh, const float *p, const float *h, const float *pre, const float *g, float *dc, float *dg,
                   long R, long C, long W) {
    for (long r = 0; r < R; r++) {
        const float *pr = p + r * W, *gr = g ? g + r * W : 0;
        float *cr = dc + r * W, *dgr = dg ? dg + r * W : 0;
        for (long k = 0; k < W; k++) cr[k] = 0.0f;
        if (dgr) for (long k = 0; k < W; k++) dgr[k] = 0.0f;
        for (long c = 0; c < C; c++) {
            long o = (r * C + c) * W;
            float *t = dh + o;
            const float *hp = h + o, *pp = pre ? pre + o : 0;
            if (dgr && gr) {
#pragma GCC ivdep
                for (long k = 0; k < W; k++) {
                    float v = hp[k] <= 0.0f ? 0.0f : t[k] + pr[k];
                    cr[k] += v; dgr[k] += v * pp[k]; t[k] = v * gr[k];
                }
            } else if (gr) {
#pragma GCC ivdep
                for (long k = 0; k < W; k++) {
                    float v = hp[k] <= 0.0f ? 0.0f : t[k] + pr[k];
                    cr[k] += v; t[k] = v * gr[k];
                }
            } else {
#pragma GCC ivdep
                for (long k = 0; k < W; k++) { float v = hp[k] <= 0.0f ? 0.0f : t[k] + pr[k]; cr[k] += v; t[k] = v; }
            }
        }
    }
}

/* Slot attention's weighting, two heads: w = p * open; wm = (w0 + w1) / 2; fit = sum_s acc_s w_s (per color and
   head); pooled = sum_s wm_s e_s; sums from +0 in slot order (torch.sum over the slots, torch.mean over the heads).
   p (R, S, 2); open, wm (R, S); acc (R, S, C); e (R, S, W); fit (R, C, 2); pooled (R, W). */
void slot_pool(const float *p, const float *open, const float *acc, const float *e, float *fit, float *wm,
               float *pooled, long R, long S, long C, long W) {
    for (long r = 0; r < R; r++) {
        float *fr = fit + r * C * 2, *pr = pooled + r * W;
        for (long i = 0; i < C * 2; i++) fr[i] = 0.0f;
        for (long k = 0; k < W; k++) pr[k] = 0.0f;
        for (long s = 0; s < S; s++) {
            long rs = r * S + s;
            float w0 = p[rs * 2] * open[rs], w1 = p[rs * 2 + 1] * open[rs], m = 0.0f;
            m += w0; m += w1; m = m * 0.5f;
            wm[rs] = m;
            const float *a = acc + rs * C, *er = e + rs * W;
            for (long c = 0; c < C; c++) { fr[2 * c] += a[c] * w0; fr[2 * c + 1] += a[c] * w1; }
#pragma GCC ivdep
            for (long k = 0; k < W; k++) pr[k] += m * er[k];
        }
    }
}

/* d_e = wm * dp and q = e * dp, per slot (the two products of d(pooled) in slot attention's backward).
   wm (R, S); dp (R, W); e, d_e, q (R, S, W). */
void slot_pooled_products(const float *wm, const float *dp, const float *e, float *d_e, float *q, long R, long S,
                          long W) {
    for (long r = 0; r < R; r++)
        for (long s = 0; s < S; s++) {
            long o = (r * S + s) * W;
            float m = wm[r * S + s];
            const float *d = dp + r * W;
#pragma GCC ivdep
            for (long k = 0; k < W; k++) { d_e[o + k] = m * d[k]; q[o + k] = e[o + k] * d[k]; }
        }
}

/* out[r, s, c, h] = acc[r, s, c] * d[r, c, h]: the product whose sum over colors is d(w) from d(fit).
   acc (R, S, C); d (R, C, H); out (R, S, C, H). */
void slot_fit_product(const float *acc, const float *d, float *out, long R, long S, long C, long H) {
    for (long r = 0; r < R; r++)
        for (long s = 0; s < S; s++)
            for (long c = 0; c < C; c++) {
                float a = acc[(r * S + s) * C + c];
                const float *dr = d + (r * C + c) * H;
                float *o = out + ((r * S + s) * C + c) * H;
                for (long h = 0; h < H; h++) o[h] = a * dr[h];
            }
}

/* ---- The color layers' chunk loops whole (networks.color_layers_forward / ColorLayers.backward): the same
   matmuls, called with the arguments ATen's addmm_impl_cpu_ gives BLAS's sgemm_ for these layouts (so the same
   bits), and the passes above between them; one call from Python per network evaluation instead of ~60. */
typedef void (*sgemm_fn)(const char *, const char *, const int *, const int *, const int *, const float *,
                         const float *, const int *, const float *, const int *, const float *, float *, const int *);
static sgemm_fn sgemm_p = 0;
static double gemm_flop_count = 0.0;  /* 2 M N K per product, as torch.utils.flop_counter counts mm and addmm */
void set_sgemm(void *f) { sgemm_p = (sgemm_fn)f; }
double gemm_flops(void) { return gemm_flop_count; }
static long max1(long x) { return x > 1 ? x : 1; }

/* out (M, N), contiguous <- beta * out + A @ B for A (M, K) with strides (a0, a1) and B (K, N) with strides
   (b0, b1); beta 0 or 1 (addmm: out holds the bias or the sum so far). As ATen: result read column-major
   (transposed when row-major), each operand transposed or not by its strides, then normalize_last_dims.
   Returns 0 when ATen would have copied an operand (not a layout used here). */
static int tgemm(long M, long N, long K, const float *A, long a0, long a1, const float *B, long b0, long b1,
                 float beta, float *out) {
    long r0 = N, r1 = 1;  /* torch's contiguous strides for (M, N) (also for N == 1 or M == 1) */
    int tc;
    const float *m1 = A, *m2 = B;
    long s1[2] = {a0, a1}, s2[2] = {b0, b1};
    if (r0 == 1 && (N == 1 || r1 >= max1(M))) tc = 0;
    else if (r1 == 1 && (M == 1 || r0 >= max1(N))) {
        tc = 1; m1 = B; m2 = A; s1[0] = b0; s1[1] = b1; s2[0] = a0; s2[1] = a1;
    } else return 0;
    long m = tc ? N : M, n = tc ? M : N, k = K;
    int ta, tb;
    if (s1[tc ? 1 : 0] == 1 && s1[tc ? 0 : 1] >= max1(m)) ta = 0;
    else if (s1[tc ? 0 : 1] == 1 && s1[tc ? 1 : 0] >= max1(k)) ta = 1;
    else return 0;
    if (s2[tc ? 1 : 0] == 1 && s2[tc ? 0 : 1] >= max1(k)) tb = 0;
    else if (s2[tc ? 0 : 1] == 1 && s2[tc ? 1 : 0] >= max1(n)) tb = 1;
    else return 0;
    long lda = s1[(ta == tc) ? 1 : 0], ldb = s2[(tb == tc) ? 1 : 0], ldc = tc ? r0 : r1;
    if (n == 1) ldc = m;  /* normalize_last_dims */
    if (ta) { if (m == 1) lda = k; } else if (k == 1) lda = m;
    if (tb) { if (k == 1) ldb = n; } else if (n == 1) ldb = k;
    int mi = (int)m, ni = (int)n, ki = (int)k, li = (int)lda, lj = (int)ldb, lk = (int)ldc;
    float one = 1.0f;
    sgemm_p(ta ? "T" : "N", tb ? "T" : "N", &mi, &ni, &ki, &one, m1, &li, m2, &lj, &beta, out, &lk);
    gemm_flop_count += 2.0 * (double)M * (double)N * (double)K;
    return 1;
}

/* color_layers_forward with the C passes: chunks of `step` rows; keep: pre/h1/h2 hold all rows (pre may be h1
   when g is null), else one chunk's. c2 (step, W2) scratch. Returns 0 if a product had an unplanned layout. */
int color_forward(const float *xc, const float *g, const float *c1, const float *color_w, const float *mix_w,
                  const float *pool_w, const float *mix_b, const float *out_w, const float *out_b, float *out,
                  float *m1, float *m2, float *pre_all, float *h1_all, float *h2_all, float *c2, long R, long C,
                  long F, long W, long W2, long step, int keep) {
    int ok = 1;
    float inv_c = (float)(1.0 / (double)C);  /* as ctypes.c_float(1.0 / C) */
    for (long r = 0; r < R; r += step) {
        long n = R - r < step ? R - r : step, b = keep ? r : 0, nc = n * C;
        float *pre = pre_all + b * C * W, *h1 = g ? h1_all + b * C * W : pre, *h2 = h2_all + b * C * W2;
        ok &= tgemm(nc, W, F, xc + r * C * F, F, 1, color_w, 1, F, 0.0f, pre);           /* x_c A^T */
        film_relu_mean(pre, g ? g + r * W : 0, c1 + r * W, h1, m1 + r * W, n, C, W, inv_c);
        for (long i = 0; i < n; i++) for (long k = 0; k < W2; k++) c2[i * W2 + k] = mix_b[k];
        ok &= tgemm(n, W2, W, m1 + r * W, W, 1, pool_w, 1, W, 1.0f, c2);                  /* mix_b + P mean */
        ok &= tgemm(nc, W2, W, h1, W, 1, mix_w, 1, W, 0.0f, h2);                          /* h1 M^T */
        film_relu_mean(h2, 0, c2, h2, m2 + r * W2, n, C, W2, inv_c);
        for (long i = 0; i < nc; i++) out[r * C + i] = out_b[0];
        ok &= tgemm(nc, 1, W2, h2, W2, 1, out_w, 1, W2, 1.0f, out + r * C);               /* out_b + h2 w */
    }
    return ok;
}

/* ColorLayers.backward's chunk loop (color_layers_backward_chunk with the C passes). d_out (R, C), dm2 (R, W2);
   g_w: out_w (1, W2), mix_w (W2, W), color_w (F, W: transposed) gradients, summed over chunks in order; d_c2, d_c1,
   d_g (R, W) (d_g may be null), d_xc (R, C, F) or null; dq (step, C, W2), dh (step, C, W), d_mean (step, W),
   xt (F, step * C) scratch. */
int color_backward(const float *d_out, const float *dm2, const float *xc, const float *g, const float *pre,
                   const float *h1_all, const float *h2_all, const float *color_w, const float *mix_w,
                   const float *pool_w, const float *out_w, float *g_out_w, float *g_mix_w, float *g_color_w,
                   float *d_c2, float *d_c1, float *d_g, float *d_xc, float *dq, float *dh, float *d_mean, float *xt,
                   long R, long C, long F, long W, long W2, long step) {
    int ok = 1;
    float inv_c = (float)(1.0 / (double)C);
    for (long r = 0; r < R; r += step) {
        long n = R - r < step ? R - r : step, nc = n * C;
        const float *h1 = h1_all + r * C * W, *h2 = h2_all + r * C * W2;
        ok &= tgemm(1, W2, nc, d_out + r * C, nc, 1, h2, W2, 1, 1.0f, g_out_w);
        relu_grad_sum(d_out + r * C, out_w, dm2 + r * W2, h2, dq, d_c2 + r * W2, n, C, W2);
        ok &= tgemm(W2, W, nc, dq, 1, W2, h1, W, 1, 1.0f, g_mix_w);
        ok &= tgemm(nc, W, W2, dq, W2, 1, mix_w, W, 1, 0.0f, dh);
        ok &= tgemm(n, W, W2, d_c2 + r * W2, W2, 1, pool_w, W, 1, 0.0f, d_mean);
        for (long i = 0; i < n * W; i++) d_mean[i] = d_mean[i] * inv_c;
        film_backward(dh, d_mean, h1, g ? pre + r * C * W : 0, g ? g + r * W : 0, d_c1 + r * W,
                      d_g ? d_g + r * W : 0, n, C, W);
        ok &= tgemm(F, W, nc, xc + r * C * F, 1, F, dh, W, 1, 1.0f, g_color_w);  /* (F, W): transposed */
        if (d_xc) {  /* d_xc^T = color_w^T dh^T (MKL's faster orientation for F = 12-14), then transposed */
            ok &= tgemm(F, nc, W, color_w, 1, F, dh, 1, W, 0.0f, xt);
            for (long i = 0; i < nc; i++) for (long f = 0; f < F; f++) d_xc[(r * C + i) * F + f] = xt[f * nc + i];
        }
    }
    return ok;
}
"""

# -ffp-contract=off: the compiler must not fuse a product and a sum that ATen rounds separately.
FLAGS = ["-O3", "-march=native", "-mprefer-vector-width=512", "-ffp-contract=off", "-fno-fast-math", "-shared",
         "-fPIC"]
ENABLED = os.environ.get("HHRC_COLOR_KERNELS", "1") != "0"  # False: always the torch ops (tests compare both)
_lib: ctypes.CDLL | None = None
_tried = False


def compile_library(source: str, stem: str) -> ctypes.CDLL:
    """``source`` built with the system's C compiler and FLAGS (cached, keyed on the source, the compiler and the
    CPU flags) and loaded; raises OSError / subprocess.SubprocessError where it cannot be built."""
    return compile_shared_library(source, stem, FLAGS)


def _build() -> ctypes.CDLL:
    lib = compile_library(SOURCE, "color_kernels")
    P, L = ctypes.c_void_p, ctypes.c_long
    lib.film_relu_mean.argtypes = [P, P, P, P, P, L, L, L, ctypes.c_float]
    lib.relu_grad_sum.argtypes = [P, P, P, P, P, P, L, L, L]
    lib.film_backward.argtypes = [P, P, P, P, P, P, P, L, L, L]
    lib.slot_pool.argtypes = [P, P, P, P, P, P, P, L, L, L, L]
    lib.slot_fit_product.argtypes = [P, P, P, L, L, L, L]
    lib.slot_pooled_products.argtypes = [P, P, P, P, P, L, L, L]
    lib.color_forward.argtypes = [P] * 16 + [L] * 6 + [ctypes.c_int]
    lib.color_backward.argtypes = [P] * 22 + [L] * 6
    lib.color_forward.restype = lib.color_backward.restype = ctypes.c_int
    lib.set_sgemm.argtypes = [P]
    lib.gemm_flops.argtypes = []
    lib.gemm_flops.restype = ctypes.c_double
    for f in (lib.film_relu_mean, lib.relu_grad_sum, lib.film_backward, lib.slot_pool, lib.slot_fit_product,
              lib.slot_pooled_products, lib.set_sgemm):
        f.restype = None
    return lib


def _torch_sgemm() -> int | None:
    """The address of the BLAS sgemm_ that torch's CPU matmuls call (MKL, inside libtorch_cpu), or None."""
    try:
        lib = ctypes.CDLL(str(Path(torch.__file__).parent / "lib" / "libtorch_cpu.so"))
        return ctypes.cast(lib.sgemm_, ctypes.c_void_p).value
    except (OSError, AttributeError):
        return None


def available() -> bool:
    """Whether the C loops are built (on first call; a failure warns once and leaves the torch ops)."""
    global _lib, _tried, _has_sgemm
    if not _tried:
        _tried = True
        if ENABLED:
            try:
                _lib = _build()
            except (OSError, subprocess.SubprocessError) as exc:
                detail = getattr(exc, "stderr", "") or exc
                warnings.warn(f"color-layer C kernels not built ({detail}); using the torch ops (same results, "
                              "slower)", RuntimeWarning, stacklevel=2)
            else:
                address = _torch_sgemm()
                if address:
                    _lib.set_sgemm(address)
                    _has_sgemm = True
    return _lib is not None


# The chunk loops whole in C (`color_forward` / `color_backward`), their matmuls through torch's own sgemm_ with
# the arguments ATen gives it: HHRC_COLOR_LOOPS=0 (or LOOPS = False) keeps the loops in Python (the C passes,
# torch.mm between them). Under a torch dispatch or function mode (torch.utils.flop_counter.FlopCounterMode) the
# Python loop runs, so that the mode sees every matmul; the C loop computes the same products (`gemm_flops`).
LOOPS = os.environ.get("HHRC_COLOR_LOOPS", "1") != "0"
_has_sgemm = False


def loops_usable(*tensors: torch.Tensor | None) -> bool:
    """Whether `color_forward` / `color_backward` may run over these tensors (see `usable`), now."""
    return (LOOPS and available() and _has_sgemm and not torch._C._len_torch_dispatch_stack()
            and not torch._C._len_torch_function_stack() and _ieee_matmuls() and usable((), *tensors))


def _ieee_matmuls() -> bool:
    """Whether torch's float32 CPU matmuls go to sgemm_ (not oneDNN at a reduced precision, which the C loops
    would not follow)."""
    mkldnn = getattr(getattr(torch.backends, "mkldnn", None), "matmul", None)
    return (torch.get_float32_matmul_precision() == "highest"
            and getattr(mkldnn, "fp32_precision", "none") in ("none", "ieee"))


def gemm_flops() -> float:
    """FLOPs of the matmuls the C loops have run in this process (2 M N K each, as FlopCounterMode counts)."""
    return float(_lib.gemm_flops()) if available() else 0.0


def color_forward(xc, g, c1, color_w, mix_w, pool_w, mix_b, out_w, out_b, out, m1, m2, pre, h1, h2, c2, step: int,
                  keep: bool) -> None:
    """`networks.color_layers_forward`'s chunk loop (with the C passes) in one call; same buffers and products."""
    R, C, F = xc.shape
    W, W2 = color_w.shape[0], mix_w.shape[0]
    ok = _lib.color_forward(_p(xc), _p(g), _p(c1), _p(color_w), _p(mix_w), _p(pool_w), _p(mix_b), _p(out_w),
                            _p(out_b), _p(out), _p(m1), _p(m2), _p(pre), _p(h1), _p(h2), _p(c2), R, C, F, W, W2,
                            step, int(keep))
    if not ok:
        raise RuntimeError("color_forward: a matmul layout ATen would have copied (not planned for)")


def color_backward(d_out, dm2, xc, g, pre, h1, h2, color_w, mix_w, pool_w, out_w, g_out_w, g_mix_w, g_color_w, d_c2,
                   d_c1, d_g, d_xc, dq, dh, xt, d_mean, step: int) -> None:
    """`networks.ColorLayers.backward`'s chunk loop (`color_layers_backward_chunk` with the C passes) in one call."""
    R, C, F = xc.shape
    W, W2 = color_w.shape[0], mix_w.shape[0]
    ok = _lib.color_backward(_p(d_out), _p(dm2), _p(xc), _p(g), _p(pre), _p(h1), _p(h2), _p(color_w), _p(mix_w),
                             _p(pool_w), _p(out_w), _p(g_out_w), _p(g_mix_w), _p(g_color_w), _p(d_c2), _p(d_c1),
                             _p(d_g), _p(d_xc), _p(dq), _p(dh), _p(d_mean), _p(xt), R, C, F, W, W2, step)
    if not ok:
        raise RuntimeError("color_backward: a matmul layout ATen would have copied (not planned for)")


# torch.sum over the colors adds them in order when the width is a multiple of two AVX-512 vectors; at other
# widths it vectorises differently (another order), so those keep the torch ops.
WIDTH_MULTIPLE = 32


def usable(widths: tuple[int, ...], *tensors: torch.Tensor | None) -> bool:
    """Whether the C loops serve layers of these widths over these tensors: contiguous float32 on the CPU
    (None: an absent optional input)."""
    if not ENABLED or any(w % WIDTH_MULTIPLE for w in widths) or not available():
        return False
    return all(t is None or (t.device.type == "cpu" and t.dtype == torch.float32 and t.is_contiguous())
               for t in tensors)


def slot_usable(n_slots: int, n_colors: int, heads: int, width: int, *tensors: torch.Tensor) -> bool:
    """Whether `slot_pool` / `slot_fit_product` serve a slot attention of this shape: two heads, and sums over the
    slots that torch.sum adds in order (up to 4 slots at any width; more only at widths multiple of 32)."""
    in_order = n_slots <= 4 or (2 * n_colors) % WIDTH_MULTIPLE == 0 and width % WIDTH_MULTIPLE == 0
    return heads == 2 and in_order and usable((), *tensors)


def _p(t: torch.Tensor | None):
    return None if t is None else t.data_ptr()


def film_relu_mean(pre, g, c1, h, m) -> None:
    """h <- relu(pre * g + c1) (addcmul; g None: pre + c1), m <- mean over colors of h. pre/h (R, C, W)."""
    R, C, W = pre.shape
    _lib.film_relu_mean(_p(pre), _p(g), _p(c1), _p(h), _p(m), R, C, W, 1.0 / C)


def relu_grad_sum(d_out, w, dm, h, dq, dsum) -> None:
    """dq <- (dm + d_out * w) where h > 0, else 0; dsum <- sum over colors of dq. h/dq (R, C, W)."""
    R, C, W = h.shape
    _lib.relu_grad_sum(_p(d_out), _p(w), _p(dm), _p(h), _p(dq), _p(dsum), R, C, W)


def film_backward(dh, p, h, pre, g, dc, dg) -> None:
    """dh <- (dh + p) where h > 0, else 0; dc <- its color sum; dg <- color sum of dh * pre (dg not None);
    then dh <- dh * g (g not None). dh/h/pre (R, C, W)."""
    R, C, W = h.shape
    _lib.film_backward(_p(dh), _p(p), _p(h), _p(pre), _p(g), _p(dc), _p(dg), R, C, W)


def slot_pool(p, open_, accepts, e, fit, w_mean, pooled) -> None:
    """Two heads: w = p * open_, w_mean <- mean of w over heads, fit <- sum over slots of accepts * w (per color and
    head), pooled <- sum over slots of w_mean * e. p (R, S, 2), open_/w_mean (R, S, 1), accepts (R, S, C), e (R, S, W)."""
    R, S, C = accepts.shape
    _lib.slot_pool(_p(p), _p(open_), _p(accepts), _p(e), _p(fit), _p(w_mean), _p(pooled), R, S, C, e.shape[-1])


def slot_fit_product(accepts, d_fit, out) -> torch.Tensor:
    """out <- accepts (R, S, C, 1) * d_fit (R, 1, C, H), written out as (R, S, C, H); returns out."""
    R, S, C = accepts.shape
    _lib.slot_fit_product(_p(accepts), _p(d_fit), _p(out), R, S, C, d_fit.shape[-1])
    return out


def slot_pooled_products(w_mean, d_pooled, e, d_e, q) -> None:
    """d_e <- w_mean (R, S, 1) * d_pooled (R, 1, W) and q <- e (R, S, W) * d_pooled, each (R, S, W)."""
    R, S, W = e.shape
    _lib.slot_pooled_products(_p(w_mean), _p(d_pooled), _p(e), _p(d_e), _p(q), R, S, W)
