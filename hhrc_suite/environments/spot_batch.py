"""``layout.free_spot`` with the costly part of each draw computed for many draws at once: the same spot, bit for bit,
and the generator left in the same state.

The put-back spot search draws up to 2 x ``FREE_SPOT_TRIES`` spots and scores each with ``layout.spot_key``; in a
crowded area no draw meets everything, so all 600 are scored, and the finger room of each
(``grasp_room.best_grasp_room``: ~30 small NumPy calls, ``rect_gaps`` on 4 x a dozen rectangle pairs) and its
distance to the other blocks (a Python ``min`` over ``norm``) took ~10% of a drop-heavy episode (9:random:1,
2026-12-24: 20 calls, 12000 draws, 5103 finger rooms). Here the draws are made a chunk at a time (one
``rng.uniform`` call gives the same numbers as that many calls of 2), their finger rooms come from one ``rect_gaps``
call over all their rectangle pairs (its rows do not depend on the other rows: tests/test_spot_batch.py), and
their distances to the other blocks from a vectorised estimate checked by ``norm`` itself where it decides; each
draw is then scored by ``spot_key`` as before, given those two values, in the same order with the same early stop.
After a stop the generator is rewound and advances by exactly the draws used.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments import layout
from hhrc_suite.environments.grasp_room import FINGER_ACROSS, FINGER_ALONG, REACH, axis, norm, rect_gaps

CHUNK = 50  # draws scored per batch (a search that stops early wastes at most this many finger rooms)
_SURE = 1e-9  # relative margin beyond which the vectorised distance decides a comparison by itself


def exact_min_dist(v: np.ndarray, approx: np.ndarray) -> float:
    """``min(norm(xy - p) for p in others)`` given ``v`` = the rows ``xy - p`` and their estimated norms ``approx``:
    ``norm`` itself on every row the estimate cannot rule out as the nearest."""
    m = approx.min()
    return min(norm(v[j]) for j in np.flatnonzero(approx <= m * (1.0 + _SURE) + 1e-300))


def near_mask(means: np.ndarray, centers: np.ndarray, reach: float) -> np.ndarray:
    """(n centers, k footprints): whether ``grasp_room.near_footprints`` keeps footprint j for a grasp at center i
    (``means``: the footprints' centres, as it computes them): ``norm(mean - c) < reach``, decided by ``norm``
    itself where the vectorised estimate is within a relative 1e-9 of ``reach``."""
    v = means[None, :, :] - centers[:, None, :]
    est = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])
    keep = est < reach * (1.0 - _SURE)
    for i, j in zip(*np.nonzero(np.abs(est - reach) <= reach * _SURE)):
        keep[i, j] = norm(v[i, j]) < reach
    return keep


def grasp_rooms(centers: np.ndarray, face_yaw: float, neighbours) -> np.ndarray:
    """``[grasp_room.best_grasp_room(c, face_yaw, neighbours) for c in centers]``, the same values: the fingers'
    footprints by the same operations (broadcast over the centres), one ``rect_gaps`` for all pairs."""
    centers = np.asarray(centers, float).reshape(-1, 2)
    out = np.ones(len(centers))
    if not len(neighbours) or not len(centers):
        return out
    nbs = np.array(neighbours)
    mid, half = 0.5 * (FINGER_ALONG[0] + FINGER_ALONG[1]), 0.5 * (FINGER_ALONG[1] - FINGER_ALONG[0])
    offs, t1s, t2s = [], [], []  # per finger (dir 0 s -1, dir 0 s +1, dir 1 s -1, dir 1 s +1), as finger_rooms
    for a in (axis(face_yaw), axis(face_yaw + np.pi / 2)):
        a = np.asarray(a, float)[:2] / max(float(np.linalg.norm(np.asarray(a, float)[:2])), 1e-12)
        a2 = a / max(float(np.linalg.norm(a)), 1e-12)  # (rect_corners normalises its axis again)
        t1, t2 = rect_corners_terms(a2, np.array([-a2[1], a2[0]]), half, FINGER_ACROSS)
        for s in (-1.0, 1.0):
            offs.append(s * mid * a)
            t1s.append(t1)
            t2s.append(t2)
    corners = ((centers[:, None, :] + np.array(offs)[None])[:, :, None, :] + np.array(t1s)[None]) + np.array(t2s)[None]
    ci, nj = np.nonzero(near_mask(nbs.mean(axis=1), centers, REACH))  # (by center, then footprint, as near_footprints)
    if not len(ci):
        return out
    fi = np.repeat(np.arange(4), len(ci))
    order = np.argsort(np.tile(ci, 4) * 4 + fi, kind="stable")  # per center: finger 0's pairs, finger 1's, ...
    ci4, fi4, nj4 = np.tile(ci, 4)[order], fi[order], np.tile(nj, 4)[order]
    gaps = rect_gaps(corners[ci4, fi4], nbs[nj4])
    bounds = np.flatnonzero(np.diff(np.r_[-1, ci4, len(centers)]))
    for b0, b1 in zip(bounds[:-1], bounds[1:]):
        out[ci4[b0]] = float(gaps[b0:b1].reshape(2, -1).min(axis=1).max())
    return out


def rect_corners_terms(a: np.ndarray, b: np.ndarray, half_along: float, half_across: float):
    """``grasp_room.rect_corners``' two corner terms for a (normalised) axis ``a`` and its normal ``b``: its corners
    are ``(center + t1) + t2``, as it sums them."""
    signs = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    return (signs[:, :1] * half_along) * a, (signs[:, 1:] * half_across) * b


def free_spot(rng: np.random.Generator, others, avoid=None, half=None, room=None, prefer=(), wide=None,
              tips=0.0) -> np.ndarray:
    """``layout.free_spot`` (see there), by chunks of draws: the same spot, ``rng`` left as it leaves it."""
    avoid = [] if avoid is None else [avoid] if np.isscalar(avoid[1]) else list(avoid)
    center = np.array(layout.ROBOT_BLOCK_AREA_CENTER, float)
    half = (np.array(layout.ROBOT_BLOCK_AREA_HALF, float) - layout.BLOCK_HALF_SIZE if half is None
            else np.asarray(half, float))
    pts = np.array([np.asarray(p, float)[:2] for p in others]).reshape(-1, 2)
    best, best_key = center, (-1, -np.inf)
    for area in [half] + ([] if wide is None else [np.maximum(half, np.asarray(wide, float))]):
        if best_key[0] == 1 and best_key[1] >= 0.0:
            break
        left = layout.FREE_SPOT_TRIES
        while left > 0 and not (best_key[0] == 1 and best_key[1] >= 0.0):
            n = min(CHUNK, left)
            state = rng.bit_generator.state
            xys = center + rng.uniform(-1.0, 1.0, (n, 2)) * area
            dists, rooms = _chunk_values(xys, pts, room, best_key)
            used = n
            for k in range(n):
                key = layout.spot_key(xys[k], others, avoid, room, prefer, tips,
                                      beat=best_key if layout.SPOT_KEY_LAZY else None,
                                      known=(dists[k], None if rooms is None else rooms[k]))
                if key is not None and key > best_key:
                    best, best_key = xys[k], key
                if best_key[0] == 1 and best_key[1] >= 0.0:
                    used = k + 1
                    break
            if used < n:  # rewind, and advance by the draws used
                rng.bit_generator.state = state
                rng.uniform(-1.0, 1.0, (used, 2))
            left -= n
    return best


def _chunk_values(xys: np.ndarray, pts: np.ndarray, room, best_key):
    """Per draw: its distance to the nearest of ``pts`` (inf with none) and (``room`` given) its finger room, or None
    for the draws whose room ``spot_key`` cannot need after ``best_key`` (it then computes it itself if it does)."""
    if len(pts):
        v = xys[:, None, :] - pts[None, :, :]
        approx = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1])
        dists = [exact_min_dist(v[k], approx[k]) for k in range(len(xys))]
    else:
        dists = [np.inf] * len(xys)
    if room is None:
        return dists, None
    beat = best_key if layout.SPOT_KEY_LAZY else None  # (the best only grows: those it rules out stay ruled out)
    # spot_key's own skip rule, on the distance before the avoid discs lower it: only a guess at which rooms to
    # batch (where it says skip and spot_key needs the room after all, spot_key computes it itself)
    need = [k for k, d in enumerate(dists) if d >= layout.MIN_SPACING or not layout.cannot_beat(beat, d, room)]
    rooms = [None] * len(xys)
    for k, r in zip(need, grasp_rooms(xys[need], room[0], room[1])):
        rooms[k] = r
    return dists, rooms
