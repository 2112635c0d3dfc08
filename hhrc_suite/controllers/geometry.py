"""Rotation helpers shared by the primitives (top-down grip frames, yaw folding)."""

from __future__ import annotations

import numpy as np
import robosuite.utils.transform_utils as T


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_error(desired: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame axis-angle taking ``current`` to ``desired``."""
    q = T.mat2quat(desired @ current.T)
    if q[3] < 0:
        q = -q
    return T.quat2axisangle(q)


def level(r: np.ndarray, axis: int) -> np.ndarray:
    """``r`` turned by the smallest rotation that points its column ``axis`` straight down."""
    down = np.array([0.0, 0.0, -1.0])
    cross = np.cross(r[:, axis], down)
    s, c = np.linalg.norm(cross), float(np.dot(r[:, axis], down))
    if s <= 1e-9:
        return r if c > 0 else rot_x(np.pi) @ r
    return T.quat2mat(T.axisangle2quat(cross / s * np.arctan2(s, c))) @ r


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def fold_yaw(yaw: float, around: float, symmetry: float = np.pi / 2) -> float:
    """The angle equivalent to ``yaw`` modulo ``symmetry`` nearest to ``around``."""
    return around + (yaw - around + symmetry / 2) % symmetry - symmetry / 2


def object_yaw(xmat: np.ndarray) -> float:
    """Yaw of a body's x axis (for a cube: any face normal; fold it with :func:`fold_yaw`)."""
    r = np.asarray(xmat).reshape(3, 3)
    # use the body axis that is most horizontal, so a cube lying on any face works
    k = int(np.argmin(np.abs(r[2, :])))
    return float(np.arctan2(r[1, k], r[0, k]))
