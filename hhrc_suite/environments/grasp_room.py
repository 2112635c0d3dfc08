"""Room for the robot's open fingers around a block: 2-D footprints on the table plane.

A top-down grasp of a cube on the table puts two open fingers beside it, along the gripper's closing
axis. A neighbouring block inside a finger's footprint stops the descent (``pick:blocked``) or the
closing (``pick:grasp_failed``). The footprint is the Panda finger's collision box measured in the
grip-site frame with the gripper open (``FINGER_ALONG`` from the pad center along the closing axis,
``FINGER_ACROSS`` half-width across it); neighbours are squares at their own yaw.
"""

from __future__ import annotations

import math

import numpy as np

from hhrc_suite.models.blocks import BLOCK_HALF_SIZE

FINGER_ALONG = (0.0316, 0.0675)  # m, a finger's extent along the closing axis from the pad center (open)
FINGER_ACROSS = 0.011  # m, half its width across that axis
# a neighbour whose center is farther than this from the grasp center cannot touch a finger
REACH = float(np.hypot(FINGER_ALONG[1], FINGER_ACROSS) + np.sqrt(2) * BLOCK_HALF_SIZE + 0.005)


def norm(v) -> float:
    """``np.linalg.norm`` of a 1-D float vector, the same value (the square root of ``v.dot(v)``, as NumPy computes
    it) without its Python overhead (~3 us a call, called ~10^5 times an episode by the put-back spot search)."""
    return math.sqrt(v.dot(v))


def rect_corners(center, axis, half_along: float, half_across: float) -> np.ndarray:
    """The 4 corners (4, 2) of a rectangle centered at ``center``, its first axis along ``axis``."""
    a = np.asarray(axis, float) / max(float(np.linalg.norm(axis)), 1e-12)
    b = np.array([-a[1], a[0]])
    c = np.asarray(center, float)[:2]
    # (row k: c + sa*h*a + sb*w*b)
    return c + (_CORNER_SIGNS[:, :1] * half_along) * a + (_CORNER_SIGNS[:, 1:] * half_across) * b


_CORNER_SIGNS = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])


def near_footprints(neighbours, c, reach: float) -> list:
    """The footprints (corner arrays) whose centre (the corners' mean) lies within ``reach`` of ``c``: each mean
    as ``n.mean(axis=0)`` gives it (the same sums of the same 4 corners), for all at once."""
    if not len(neighbours):
        return []
    means = np.array(neighbours).mean(axis=1) - c
    return [n for n, v in zip(neighbours, means) if norm(v) < reach]


def face_axis(xmat) -> np.ndarray:
    """A horizontal-ish axis (3,) along a cube's faces: its x axis, or, for a cube lying on another face
    (a fumbled one tumbles; its x axis is then near vertical), its most horizontal axis."""
    r = np.asarray(xmat, float).reshape(3, 3)
    return r[:, 0] if abs(r[2, 0]) <= 0.7 else r[:, int(np.argmin(np.abs(r[2, :])))]


def block_square(center, xmat) -> np.ndarray:
    """Footprint of an upright cube (corners, (4, 2)) from its center and rotation matrix."""
    return rect_corners(center, face_axis(xmat)[:2], BLOCK_HALF_SIZE, BLOCK_HALF_SIZE)


def block_square_at(xy, yaw: float) -> np.ndarray:
    """Footprint corners of an upright cube at ``xy`` whose faces are at ``yaw``."""
    return rect_corners(xy, axis(yaw), BLOCK_HALF_SIZE, BLOCK_HALF_SIZE)


def rect_gaps(pa: np.ndarray, pb: np.ndarray) -> np.ndarray:
    """Signed distances (m) of many rectangle pairs (corners in order), ``pa``, ``pb`` of shape (n, 4, 2) ->
    (n,): > 0 apart (the nearest vertex-to-edge distance), <= 0 overlapping (minus the smallest overlap
    along the rectangles' axes)."""
    edges = np.concatenate([pa[:, 1:3] - pa[:, 0:2], pb[:, 1:3] - pb[:, 0:2]], axis=1)  # (n, 4, 2): both rects' axes
    normal = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    normal /= np.maximum(np.linalg.norm(normal, axis=-1, keepdims=True), 1e-12)
    proj_a = np.einsum("nkd,njd->nkj", normal, pa)
    proj_b = np.einsum("nkd,njd->nkj", normal, pb)
    overlap = np.minimum(proj_a.max(-1) - proj_b.min(-1), proj_b.max(-1) - proj_a.min(-1))  # (n, 4)
    apart = np.full(len(pa), np.inf)
    for p_set, q in ((pa, pb), (pb, pa)):  # vertex-to-edge distances, both ways
        q0, q1 = q, np.roll(q, -1, axis=1)
        ab = q1 - q0  # (n, 4, 2)
        ap = p_set[:, :, None, :] - q0[:, None, :, :]  # (n, 4 vertices, 4 edges, 2)
        t = np.clip(np.einsum("nvek,nek->nve", ap, ab) / np.maximum(np.einsum("nek,nek->ne", ab, ab), 1e-18)[:, None],
                    0, 1)
        d = np.linalg.norm(ap - t[..., None] * ab[:, None], axis=-1)
        apart = np.minimum(apart, d.min(axis=(1, 2)))
    return np.where((overlap <= 0).any(axis=1), apart, -overlap.min(axis=1))


def finger_room(center, closing_dir, neighbours) -> float:
    """Smallest gap (m) between the two open fingers of a grasp centered at ``center`` with closing
    axis ``closing_dir`` (world xy) and the neighbours' footprints (list of corner arrays)."""
    return float(finger_rooms(center, [closing_dir], neighbours)[0])


def finger_rooms(center, closing_dirs, neighbours) -> np.ndarray:
    """:func:`finger_room` for several closing axes at once (an array, one room per axis)."""
    c = np.asarray(center, float)[:2]
    near = near_footprints(neighbours, c, REACH)
    if not near:
        return np.ones(len(closing_dirs))
    mid, half = 0.5 * (FINGER_ALONG[0] + FINGER_ALONG[1]), 0.5 * (FINGER_ALONG[1] - FINGER_ALONG[0])
    fingers = []
    for a in closing_dirs:
        a = np.asarray(a, float)[:2] / max(float(np.linalg.norm(np.asarray(a, float)[:2])), 1e-12)
        fingers += [rect_corners(c + s * mid * a, a, half, FINGER_ACROSS) for s in (-1.0, 1.0)]
    f = np.repeat(np.array(fingers), len(near), axis=0)
    nb = np.tile(np.array(near), (len(fingers), 1, 1))
    return rect_gaps(f, nb).reshape(len(closing_dirs), -1).min(axis=1)


def axis(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw), np.sin(yaw)])


def best_grasp_room(center, face_yaw: float, neighbours) -> float:
    """Finger room of the better of a cube's two face-aligned grasps (closing across its faces)."""
    return float(finger_rooms(center, [axis(face_yaw), axis(face_yaw + np.pi / 2)], neighbours).max())


def roomiest_yaw(center, neighbours, n: int = 9, start: float = 0.0, tol: float = 0.001) -> float:
    """The face yaw that leaves a cube at ``center`` the most finger room: ``start`` unless one of ``n``
    in [0, 90 deg) gives more than ``tol`` more (a block with room enough keeps its yaw)."""
    yaws = np.concatenate([[start], np.arange(n) * (np.pi / 2) / n])
    rooms = finger_rooms(center, [axis(y + k * np.pi / 2) for y in yaws for k in (0, 1)], neighbours)
    best = rooms.reshape(n + 1, 2).max(axis=1)
    return float(start if best[0] >= best.max() - tol else yaws[int(np.argmax(best))])


# A cramped face-aligned grasp (both open fingers' footprints within ROOM_WANTED of a neighbour) is refined: the
# closing axis turned off the cube's faces by up to GRASP_TURNS and the grasp point moved along the closing axis
# (at most the room the open pads leave beside the cube, less SHIFT_MARGIN; ACROSS_SHIFTS across it). Task
# seed 5, random, task 17: block0 with block9 8 cm away along the closing axis (its corner toward the grasp) and
# block19 5.6 cm away across it; both face grasps had -14.9 / -33.8 mm of finger room, the better one was taken
# and the open finger2 came down 4.86 mm into block9's corner. Closing on a turned cube turns it onto the pads.
ROOM_WANTED = 0.005  # m: finger room a face grasp needs to be taken as it is (layout.ROOM_NEEDED's figure)
GRASP_TURNS = np.radians(np.arange(-25.0, 25.1, 5.0))  # closing axis off the cube's faces
SHIFT_MARGIN = 0.005  # m: a moved grasp point keeps the near open pad this far from the cube's side
SHIFT_STEP = 0.0025  # m: grasp points along the closing axis this far apart
# m: grasp points across the closing axis. Only 0: closing centers the cube along the closing axis, not across it, and
# a cube held 4 mm off across the pads went into h1's palm off its usual place; h2's push of a refusal then lost the
# block's top (seed 6 task 17 and seed 0 task 0, random: 1 of 12 and 1 of 10 pushes not in contact; 0 with (0.0,))
ACROSS_SHIFTS = (0.0,)
# Near the robot's pedestal BlockChooser.grasp_yaw takes the smaller wrist turn from the gripper's yaw (<= 45 deg,
# block_choice.NEAR_PEDESTAL): a wrist turned farther there has the OSC swing the hand sideways as it lowers (joint 5 turns
# instead of joint 7). A refined grasp there turns the wrist at most max(WRIST_BOUND, the face grasp's own turn). Task
# seed 2, random, task 3 (block1 0.37 m from the pedestal's axis, between block9 and block7): the 25 deg refinement of
# the 29 deg face grasp (the roomiest, 1.5 mm) turned the wrist 54 deg, the hand swung 13 mm off in the descent and the
# open finger1 went 4.69 mm into block9 (the same block at wrist turns -75..+45 deg: xy error <= 2.7 mm; +50: 5.2;
# +54: 21)
WRIST_BOUND = np.radians(45.0)


def _fingers_at(centers: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Both open fingers' footprints (2n, 4, 2) of grasps centered at ``centers`` (n, 2), closing axes ``dirs``."""
    mid, half = 0.5 * (FINGER_ALONG[0] + FINGER_ALONG[1]), 0.5 * (FINGER_ALONG[1] - FINGER_ALONG[0])
    return np.array([rect_corners(c + s * mid * a, a, half, FINGER_ACROSS)
                     for c, a in zip(centers, dirs) for s in (-1.0, 1.0)])


def grasp_candidates(center, closing_dir, open_gap: float, turns=GRASP_TURNS):
    """(turns (n,), centers (n, 2), closing axes (n, 2)): the refined grasps of a cube at ``center`` whose face grasp
    closes along ``closing_dir``, for fingers whose pads open ``open_gap`` apart; the face grasp first."""
    c = np.asarray(center, float)[:2]
    a0 = np.asarray(closing_dir, float)[:2] / max(float(np.linalg.norm(np.asarray(closing_dir, float)[:2])), 1e-12)
    out_t, out_c, out_a = [0.0], [c], [a0]
    for t in turns:
        r = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
        a = r @ a0
        b = np.array([-a[1], a[0]])
        width = 2 * BLOCK_HALF_SIZE * (abs(np.cos(t)) + abs(np.sin(t)))  # the turned cube along the closing axis
        reach = 0.5 * (open_gap - width) - SHIFT_MARGIN
        k = int(np.floor(max(reach, 0.0) / SHIFT_STEP))
        for s_along in SHIFT_STEP * np.arange(-k, k + 1):
            for s_across in ACROSS_SHIFTS:
                if t == 0.0 and s_along == 0.0 and s_across == 0.0:
                    continue
                out_t.append(float(t))
                out_c.append(c + s_along * a + s_across * b)
                out_a.append(a)
    return np.array(out_t), np.array(out_c), np.array(out_a)


def bounded_turns(wrist: float, turns=GRASP_TURNS, bound: float = WRIST_BOUND) -> np.ndarray:
    """The refinement ``turns`` that keep the wrist within max(``bound``, |``wrist``|) of the gripper's yaw, for a face
    grasp whose wrist turn is ``wrist`` (rad)."""
    turns = np.asarray(turns, float)
    return turns[np.abs(wrist + turns) <= max(bound, abs(wrist)) + 1e-9]


def roomier_grasp(center, closing_dir, neighbours, open_gap: float, want: float = ROOM_WANTED, wrist=None):
    """(turn rad, offset (2,) m, room m): the face grasp (0, 0, its room) if its open fingers keep ``want`` room to
    the neighbours' footprints; else, of :func:`grasp_candidates`, the least turned and moved one that keeps
    ``want``, or the roomiest if none does (kept only if roomier than the face grasp). ``wrist``: the face grasp's
    wrist turn (rad) where the wrist is bounded (near the robot's pedestal): only :func:`bounded_turns`."""
    c = np.asarray(center, float)[:2]
    face = finger_room(c, closing_dir, neighbours)
    if face >= want:
        return 0.0, np.zeros(2), face
    turns, centers, dirs = grasp_candidates(c, closing_dir, open_gap,
                                            GRASP_TURNS if wrist is None else bounded_turns(wrist))
    moved = float(np.max(np.linalg.norm(centers - c, axis=1)))
    near = near_footprints(neighbours, c, REACH + moved)
    fingers = _fingers_at(centers, dirs)
    f = np.repeat(fingers, len(near), axis=0)
    nb = np.tile(np.array(near), (len(fingers), 1, 1))
    rooms = rect_gaps(f, nb).reshape(len(centers), -1).min(axis=1)
    rooms[0] = face
    cost = np.abs(turns) / GRASP_TURNS.max() + np.linalg.norm(centers - c, axis=1) / 0.015
    ok = np.flatnonzero(rooms >= want)
    k = int(ok[np.argmin(cost[ok])]) if len(ok) else int(np.argmax(rooms))
    return float(turns[k]), centers[k] - c, float(rooms[k])
