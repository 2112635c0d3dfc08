"""The elementwise passes of `networks.ColorLayers` as three small C loops, built once with the system's C
compiler (cached under ~/.cache/hhrc_suite/kernels, or HHRC_KERNEL_CACHE) and called through ctypes;
without a compiler (or with HHRC_COLOR_KERNELS=0, or `ENABLED = False`) the torch ops run instead.

Each loop does, in one pass over a (rows, colors, width) tensor, what took three to five ATen passes
(FiLM, bias, ReLU, the color sum), and every float operation is the one the ATen op performs, so the
results are bitwise those of the torch path: addcmul is one fused multiply-add, ReLU is `0 > x ? 0 : x`
(it keeps -0 and NaN), threshold_backward zeroes where the activation is <= 0, and the color sums start
from +0 and add the colors in order. `tests/test_networks.py` checks the equality, bit for bit.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import tempfile
import warnings
from pathlib import Path

import torch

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
"""

# -ffp-contract=off: the compiler must not fuse a product and a sum that ATen rounds separately.
FLAGS = ["-O3", "-march=native", "-mprefer-vector-width=512", "-ffp-contract=off", "-fno-fast-math", "-shared",
         "-fPIC"]
ENABLED = os.environ.get("HHRC_COLOR_KERNELS", "1") != "0"  # False: always the torch ops (tests compare both)
_lib: ctypes.CDLL | None = None
_tried = False


def _cpu_flags() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return line
    except OSError:
        pass
    return platform.processor()


def _build() -> ctypes.CDLL:
    cc = os.environ.get("CC", "cc")
    version = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30, check=True).stdout
    key = hashlib.sha256("\0".join([SOURCE, *FLAGS, version, platform.machine(), _cpu_flags()]).encode()).hexdigest()
    cache = Path(os.environ.get("HHRC_KERNEL_CACHE", Path.home() / ".cache" / "hhrc_suite" / "kernels"))
    lib_path = cache / f"color_kernels_{key[:16]}.so"
    if not lib_path.exists():
        cache.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=cache) as tmp:  # built aside, then renamed: concurrent runs are safe
            src, out = Path(tmp) / "k.c", Path(tmp) / "k.so"
            src.write_text(SOURCE)
            subprocess.run([cc, *FLAGS, str(src), "-o", str(out), "-lm"], capture_output=True, text=True,
                           timeout=120, check=True)
            os.replace(out, lib_path)
    lib = ctypes.CDLL(str(lib_path))
    P, L = ctypes.c_void_p, ctypes.c_long
    lib.film_relu_mean.argtypes = [P, P, P, P, P, L, L, L, ctypes.c_float]
    lib.relu_grad_sum.argtypes = [P, P, P, P, P, P, L, L, L]
    lib.film_backward.argtypes = [P, P, P, P, P, P, P, L, L, L]
    lib.slot_pool.argtypes = [P, P, P, P, P, P, P, L, L, L, L]
    lib.slot_fit_product.argtypes = [P, P, P, L, L, L, L]
    lib.slot_pooled_products.argtypes = [P, P, P, P, P, L, L, L]
    for f in (lib.film_relu_mean, lib.relu_grad_sum, lib.film_backward, lib.slot_pool, lib.slot_fit_product,
              lib.slot_pooled_products):
        f.restype = None
    return lib


def available() -> bool:
    """Whether the C loops are built (on first call; a failure warns once and leaves the torch ops)."""
    global _lib, _tried
    if not _tried:
        _tried = True
        if ENABLED:
            try:
                _lib = _build()
            except (OSError, subprocess.SubprocessError) as exc:
                detail = getattr(exc, "stderr", "") or exc
                warnings.warn(f"color-layer C kernels not built ({detail}); using the torch ops (same results, "
                              "slower)", RuntimeWarning, stacklevel=2)
    return _lib is not None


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
