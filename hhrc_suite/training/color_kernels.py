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
    for f in (lib.film_relu_mean, lib.relu_grad_sum, lib.film_backward):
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
