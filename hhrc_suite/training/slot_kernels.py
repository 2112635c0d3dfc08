"""`networks.SlotAttention`'s formula and its backward as two C loops over the rows (built with
`color_kernels.compile_library`, called through ctypes): one call each way instead of ~10 torch ops forward and
~20 backward, whose products are tiny (a slot's 8 inputs to 32 units, 32 units to 2 heads) and cost MKL's
per-call overhead (2-5 GFLOP/s at these shapes on the CPU) rather than FLOPs.

Same math, other float bits: the products are summed in this code's order (the weight gradients over rows in
float blocks of 16 rows, the blocks in double), not MKL's, so results agree with the torch ops to float32
rounding (tests/test_networks.py compares outputs and every gradient, and one PEARL gradient step). The same
products run, so the FLOPs are the torch path's; under a torch dispatch or function mode (FlopCounterMode) the
torch ops run, so the counter sees them. ``HHRC_SLOT_KERNEL=0`` (or ``ENABLED = False``) keeps the torch ops
(`networks.SlotAttend`). Since the same session also changed the color layers' backward products (their
orientation) and the first layer's per-row terms (`head_layers`), that alone does not give the bits of runs made
before 2026-12-24 (the structured nets; the MLP nets are untouched): check such runs out at their commit.

`observation_features` gathers what a color net with slots reads from the observation in one C pass, bit for bit
the torch ops' values (gathers, 0/1 flags, one product and one max per slot).
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import warnings

import torch

from hhrc_suite.training import color_kernels

SOURCE = r"""
#include <math.h>
typedef float v8 __attribute__((vector_size(32)));  /* 8 floats (GCC/Clang vector extension) */
static inline v8 ld(const float *p) { v8 v; __builtin_memcpy(&v, p, sizeof v); return v; }
static inline void st(float *p, v8 v) { __builtin_memcpy(p, &v, sizeof v); }
static inline float hsum(v8 v) { float s = 0.0f; for (int i = 0; i < 8; i++) s += v[i]; return s; }
static inline float dot(const float *a, const float *b, long n) {  /* n a multiple of 8 */
    v8 acc = {0};
    for (long i = 0; i < n; i += 8) acc += ld(a + i) * ld(b + i);
    return hsum(acc);
}

/* Two heads, rows r, slots s (S <= 16): e = relu(Eb + E [u, z]); l_h = Sb_h + Sw_h . e, -1e9 where open == 0;
   p = softmax over s; w = p * open; wm = mean_h w; fit_ch = sum_s acc_sc w_sh; pooled = sum_s wm_s e_s.
   u (R,S,NU), z (R,S,K), acc (R,S,C), open (R,S), EwT (NU+K, W) = E transposed, Eb (W), Sw (2,W), Sb (2) ->
   e (R,S,W), p (R,S,2), wm (R,S), fit (R,C,2), pooled (R,W). W a multiple of 8, NU + K <= 16, C <= 32. */
void slot_forward(const float *u, const float *z, const float *acc, const float *open, const float *EwT,
                  const float *Eb, const float *Sw, const float *Sb, float *e, float *p, float *wm, float *fit,
                  float *pooled, long R, long S, long NU, long K, long C, long W) {
    float lg[32], x[16];
    for (long r = 0; r < R; r++) {
        for (long s = 0; s < S; s++) {
            long rs = r * S + s;
            float *er = e + rs * W;
            for (long j = 0; j < NU + K; j++) x[j] = j < NU ? u[rs * NU + j] : z[rs * K + j - NU];
            v8 l0 = {0}, l1 = {0}, zero = {0};
            for (long w = 0; w < W; w += 8) {
                v8 t = ld(Eb + w);
                for (long j = 0; j < NU + K; j++) t += ld(EwT + j * W + w) * x[j];
                t = (v8)((__attribute__((vector_size(32))) int)(t > zero) & (__attribute__((vector_size(32))) int)t);
                st(er + w, t);
                l0 += ld(Sw + w) * t;
                l1 += ld(Sw + W + w) * t;
            }
            int closed = open[rs] == 0.0f;
            lg[2 * s] = closed ? -1e9f : Sb[0] + hsum(l0);
            lg[2 * s + 1] = closed ? -1e9f : Sb[1] + hsum(l1);
        }
        for (int h = 0; h < 2; h++) {
            float m = lg[h], sum = 0.0f;
            for (long s = 1; s < S; s++) m = lg[2 * s + h] > m ? lg[2 * s + h] : m;
            for (long s = 0; s < S; s++) {  /* exp(-1e9 - m): 0, without libm's underflow path */
                float d = lg[2 * s + h] - m, v = d < -104.0f ? 0.0f : expf(d);
                p[(r * S + s) * 2 + h] = v; sum += v;
            }
            float inv = 1.0f / sum;
            for (long s = 0; s < S; s++) p[(r * S + s) * 2 + h] *= inv;
        }
        float *pr = pooled + r * W, f0[32], f1[32];  /* fit per head, colors contiguous */
        for (long c = 0; c < C; c++) f0[c] = f1[c] = 0.0f;
        for (long w = 0; w < W; w += 8) {
            v8 t = {0};
            for (long s = 0; s < S; s++) {
                long rs = r * S + s;
                t += ld(e + rs * W + w) * ((p[rs * 2] * open[rs] + p[rs * 2 + 1] * open[rs]) * 0.5f);
            }
            st(pr + w, t);
        }
        for (long s = 0; s < S; s++) {
            long rs = r * S + s;
            float w0 = p[rs * 2] * open[rs], w1 = p[rs * 2 + 1] * open[rs];
            const float *a = acc + rs * C;
            wm[rs] = (w0 + w1) * 0.5f;
            for (long c = 0; c < C; c++) { f0[c] += a[c] * w0; f1[c] += a[c] * w1; }
        }
        for (long c = 0; c < C; c++) { fit[(r * C + c) * 2] = f0[c]; fit[(r * C + c) * 2 + 1] = f1[c]; }
    }
}

/* networks.ColorEquivariantNet.observation_features with slots, exactly (gathers, 0/1 flags, one product, one max):
   per row of obs (R, D): color_x[i] = obs[cidx[i]] (NC), glob_x[i] = obs[gidx[i]] (NG); per slot s: status st_k =
   obs[sidx[4s + k]], accepts a_c = obs[aidx[C s + c]] > 0, open = st0 * (1 - st1), started = open * (st2 > 0),
   ruled out = max_c a_c * obs[ridx[c]]; u = [st0..3, started, ruled out] (R, S, 6); closed = open == 0. */
void obs_features(const float *obs, long R, long D, const long *cidx, long NC, const long *gidx, long NG,
                  const long *sidx, const long *aidx, const long *ridx, long S, long C, float *color_x, float *glob_x,
                  float *u, float *acc, float *open, unsigned char *closed) {
    for (long r = 0; r < R; r++) {
        const float *o = obs + r * D;
        for (long i = 0; i < NC; i++) color_x[r * NC + i] = o[cidx[i]];
        for (long i = 0; i < NG; i++) glob_x[r * NG + i] = o[gidx[i]];
        for (long s = 0; s < S; s++) {
            long rs = r * S + s;
            float *ur = u + rs * 6, *ar = acc + rs * C, ruled = 0.0f;
            for (int k = 0; k < 4; k++) ur[k] = o[sidx[4 * s + k]];
            float op = ur[0] * (1.0f - ur[1]);
            for (long c = 0; c < C; c++) {
                ar[c] = o[aidx[C * s + c]] > 0.0f ? 1.0f : 0.0f;
                float v = ar[c] * o[ridx[c]];
                ruled = c == 0 || v > ruled ? v : ruled;
            }
            ur[4] = op * (ur[2] > 0.0f ? 1.0f : 0.0f);
            ur[5] = ruled;
            open[rs] = op;
            closed[rs] = op == 0.0f;
        }
    }
}

#define BLOCK 16
/* The backward of slot_forward. d_fit (R,C,2) and d_pooled (R,W) may be null (zero); dz (R,S,K) null: not
   wanted. Writes gEwT (NU+K, W) (E's gradient transposed), gEb (W), gSw (2,W), gSb (2): sums over rows, in float
   blocks of BLOCK rows added up in double. W <= 64 (a multiple of 8), NU + K <= 16. */
void slot_backward(const float *u, const float *z, const float *acc, const float *open, const float *EwT,
                   const float *Sw, const float *e, const float *p, const float *wm, const float *d_fit,
                   const float *d_pooled, float *gEwT, float *gEb, float *gSw, float *gSb, float *dz, long R, long S,
                   long NU, long K, long C, long W) {
    long NI = NU + K;
    float bE[16 * 64], bEb[64], bS[2 * 64], bSb[2], de[64], dl[32], x[16];
    double tE[16 * 64] = {0}, tEb[64] = {0}, tS[2 * 64] = {0}, tSb[2] = {0};
    v8 zero = {0};
    for (long r0 = 0; r0 < R; r0 += BLOCK) {
        for (long i = 0; i < NI * W; i++) bE[i] = 0.0f;
        for (long i = 0; i < W; i++) { bEb[i] = 0.0f; bS[i] = 0.0f; bS[W + i] = 0.0f; }
        bSb[0] = bSb[1] = 0.0f;
        for (long r = r0; r < R && r < r0 + BLOCK; r++) {
            const float *dp = d_pooled ? d_pooled + r * W : 0, *df = d_fit ? d_fit + r * C * 2 : 0;
            for (long s = 0; s < S; s++) {  /* d(w) * open = d(p) */
                long rs = r * S + s;
                float dwm = dp ? dot(e + rs * W, dp, W) * 0.5f : 0.0f, d0 = dwm, d1 = dwm;
                if (df) for (long c = 0; c < C; c++) { d0 += acc[rs * C + c] * df[2 * c]; d1 += acc[rs * C + c] * df[2 * c + 1]; }
                dl[2 * s] = d0 * open[rs];
                dl[2 * s + 1] = d1 * open[rs];
            }
            for (int h = 0; h < 2; h++) {  /* softmax backward: d(l) = p (d(p) - sum_s p d(p)) */
                float sd = 0.0f;
                for (long s = 0; s < S; s++) sd += p[(r * S + s) * 2 + h] * dl[2 * s + h];
                for (long s = 0; s < S; s++) dl[2 * s + h] = p[(r * S + s) * 2 + h] * (dl[2 * s + h] - sd);
            }
            for (long s = 0; s < S; s++) {
                long rs = r * S + s;
                const float *er = e + rs * W;
                float l0 = dl[2 * s], l1 = dl[2 * s + 1], mw = wm[rs];
                for (long j = 0; j < NI; j++) x[j] = j < NU ? u[rs * NU + j] : z[rs * K + j - NU];
                for (long w = 0; w < W; w += 8) {
                    v8 ev = ld(er + w), v = ld(Sw + w) * l0 + ld(Sw + W + w) * l1;
                    if (dp) v += ld(dp + w) * mw;
                    v = (v8)((__attribute__((vector_size(32))) int)(ev > zero) & (__attribute__((vector_size(32))) int)v);
                    st(de + w, v);
                    st(bS + w, ld(bS + w) + ev * l0);
                    st(bS + W + w, ld(bS + W + w) + ev * l1);
                    st(bEb + w, ld(bEb + w) + v);
                    for (long j = 0; j < NI; j++) st(bE + j * W + w, ld(bE + j * W + w) + v * x[j]);
                }
                bSb[0] += l0; bSb[1] += l1;
                if (dz) for (long j = 0; j < K; j++) dz[rs * K + j] = dot(EwT + (NU + j) * W, de, W);
            }
        }
        for (long i = 0; i < NI * W; i++) tE[i] += bE[i];
        for (long i = 0; i < W; i++) { tEb[i] += bEb[i]; tS[i] += bS[i]; tS[W + i] += bS[W + i]; }
        tSb[0] += bSb[0]; tSb[1] += bSb[1];
    }
    for (long i = 0; i < NI * W; i++) gEwT[i] = (float)tE[i];
    for (long i = 0; i < W; i++) { gEb[i] = (float)tEb[i]; gSw[i] = (float)tS[i]; gSw[W + i] = (float)tS[W + i]; }
    gSb[0] = (float)tSb[0]; gSb[1] = (float)tSb[1];
}
"""

ENABLED = os.environ.get("HHRC_SLOT_KERNEL", "1") != "0"
_lib: ctypes.CDLL | None = None
_tried = False


def available() -> bool:
    """Whether the loops are built (on first call; a failure warns once and leaves the torch ops)."""
    global _lib, _tried
    if not _tried:
        _tried = True
        try:
            lib = color_kernels.compile_library(SOURCE, "slot_kernels")
        except (OSError, subprocess.SubprocessError) as exc:
            warnings.warn(f"slot attention C loops not built ({getattr(exc, 'stderr', '') or exc}); using the torch "
                          "ops", RuntimeWarning, stacklevel=2)
        else:
            P, L = ctypes.c_void_p, ctypes.c_long
            lib.slot_forward.argtypes = [P] * 13 + [L] * 6
            lib.slot_backward.argtypes = [P] * 16 + [L] * 6
            lib.obs_features.argtypes = [P, L, L, P, L, P, L, P, P, P, L, L, P, P, P, P, P, P]
            lib.slot_forward.restype = lib.slot_backward.restype = lib.obs_features.restype = None
            _lib = lib
    return _lib is not None


def usable(u, z, accepts, embed_w, score_w) -> bool:
    """Whether the C loops serve this call: float32 on the CPU, two heads, up to 16 slots and 32 colors, 16 inputs a slot and 64
    units (a multiple of 8), and no torch dispatch or function mode active (FlopCounterMode sees the torch ops)."""
    S, W, H = u.shape[1], embed_w.shape[0], score_w.shape[0]
    return (ENABLED and H == 2 and S <= 16 and accepts.shape[-1] <= 32 and embed_w.shape[1] <= 16 and W <= 64 and W % 8 == 0
            and all(t.device.type == "cpu" and t.dtype == torch.float32 for t in (u, z, accepts, embed_w, score_w))
            and not torch._C._len_torch_dispatch_stack() and not torch._C._len_torch_function_stack() and available())


def _p(t: torch.Tensor | None):
    return None if t is None else t.data_ptr()


def forward(u, z, accepts, open_, embed_w, embed_b, score_w, score_b):
    """`networks.slot_attend_forward` in one C call: ((fit (R, C, 2), pooled (R, W)), (e, p, w_mean)) on contiguous
    u (R, S, NU), z (R, S, K), accepts (R, S, C), open_ (R, S, 1)."""
    R, S, NU = u.shape
    K, C, W = z.shape[-1], accepts.shape[-1], embed_w.shape[0]
    e, p, wm = u.new_empty(R, S, W), u.new_empty(R, S, 2), u.new_empty(R, S, 1)
    fit, pooled = u.new_empty(R, C, 2), u.new_empty(R, W)
    ew_t = embed_w.detach().t().contiguous()
    _lib.slot_forward(_p(u), _p(z), _p(accepts), _p(open_), _p(ew_t), _p(embed_b), _p(score_w), _p(score_b), _p(e),
                      _p(p), _p(wm), _p(fit), _p(pooled), R, S, NU, K, C, W)
    return (fit, pooled), (e, p, wm)


class SlotAttendC(torch.autograd.Function):
    """`networks.SlotAttend` (same inputs and outputs) with the C loops."""

    @staticmethod
    def forward(ctx, u, z, accepts, open_, closed, embed_w, embed_b, score_w, score_b):
        (fit, pooled), (e, p, wm) = forward(u, z, accepts, open_, embed_w, embed_b, score_w, score_b)
        ctx.save_for_backward(u, z, accepts, open_, e, p, wm, embed_w, score_w)
        return fit, pooled

    @staticmethod
    def backward(ctx, d_fit, d_pooled):
        u, z, accepts, open_, e, p, wm, embed_w, score_w = ctx.saved_tensors
        R, S, NU = u.shape
        K, C, W = z.shape[-1], accepts.shape[-1], embed_w.shape[0]
        g_ew_t, g_eb, g_sw, g_sb = u.new_empty(NU + K, W), u.new_empty(W), u.new_empty(2, W), u.new_empty(2)
        d_z = u.new_empty(R, S, K) if ctx.needs_input_grad[1] else None
        d_fit = None if d_fit is None else d_fit.contiguous()
        d_pooled = None if d_pooled is None else d_pooled.contiguous()
        _lib.slot_backward(_p(u), _p(z), _p(accepts), _p(open_), _p(embed_w.t().contiguous()), _p(score_w), _p(e),
                           _p(p), _p(wm), _p(d_fit), _p(d_pooled), _p(g_ew_t), _p(g_eb), _p(g_sw), _p(g_sb), _p(d_z),
                           R, S, NU, K, C, W)
        return None, d_z, None, None, None, g_ew_t.t().contiguous(), g_eb, g_sw, g_sb


def attend(u, z, accepts, open_, closed, embed_w, embed_b, score_w, score_b):
    """(fit, pooled) of `networks.SlotAttention` with the C loops, with a gradient where an input wants one."""
    u, z, accepts, open_ = u.contiguous(), z.contiguous(), accepts.contiguous(), open_.contiguous()
    args = (u, z, accepts, open_, closed, embed_w, embed_b, score_w, score_b)
    if torch.is_grad_enabled() and any(t.requires_grad for t in args):
        return SlotAttendC.apply(*args)
    return forward(u, z, accepts, open_, embed_w, embed_b, score_w, score_b)[0]


def observation_features(obs, color_index, global_index, status_index, accept_index, refused_index):
    """`networks.ColorEquivariantNet.observation_features` of a net with slots in one C pass, the same values bit for
    bit (gathers, 0/1 flags, one product and one max per slot); None where it does not serve (then the torch ops)."""
    if not (ENABLED and obs.dtype == torch.float32 and obs.device.type == "cpu" and obs.is_contiguous()
            and obs.dim() >= 2 and status_index.shape[1] == 4 and available()):
        return None
    lead, D = obs.shape[:-1], obs.shape[-1]
    R, S, C = obs.numel() // D, status_index.shape[0], accept_index.shape[1]
    color_x, glob_x = obs.new_empty(*lead, *color_index.shape), obs.new_empty(*lead, global_index.shape[0])
    u, accepts, open_ = obs.new_empty(*lead, S, 6), obs.new_empty(*lead, S, C), obs.new_empty(*lead, S, 1)
    closed = torch.empty(*lead, S, 1, dtype=torch.bool)
    _lib.obs_features(_p(obs), R, D, _p(color_index), color_index.numel(), _p(global_index), global_index.numel(),
                      _p(status_index), _p(accept_index), _p(refused_index), S, C, _p(color_x), _p(glob_x), _p(u),
                      _p(accepts), _p(open_), _p(closed))
    return color_x, glob_x, (u, accepts, open_, closed)
