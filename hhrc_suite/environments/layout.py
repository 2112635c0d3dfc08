"""Where blocks lie: the initial layout sampler, h1's keep-out zone, free spots, the robot's reach.

The layout uses the *layout* generator of :func:`hhrc_suite.tasks.rng.make_rngs` (never the
humans'), so the game's random numbers do not depend on the physics.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
from robosuite.utils.placement_samplers import ObjectPositionSampler

from hhrc_suite.environments.grasp_room import best_grasp_room, block_square_at, norm, rect_gaps, roomiest_yaw
from hhrc_suite.models.arenas import (
    H1_YAW,
    HANDOVER_POS,
    ROBOT_BLOCK_AREA_CENTER,
    ROBOT_BLOCK_AREA_HALF,
    TABLE_TOP_Z,
)
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE

MIN_SPACING = 0.085  # m, center distance a free spot keeps from every other block
ROOM_NEEDED = 0.005  # m, room a free spot leaves the robot's open fingers (environments/grasp_room.py)
FREE_SPOT_TRIES = 300
# free_spot skips the finger room of draws that cannot beat the best so far (same spot, ~3x less CPU)
SPOT_KEY_LAZY = True
FALLBACK_ROOM_FIRST = True  # a put-back spot short of spacing: one with finger room first (spot_key)
SPOT_BATCH = True  # free_spot's draws scored by chunks (spot_batch.py: the same spot, ~10x less CPU in a full area)
BODY_CLEAR = 0.005  # m: ... and with the block's footprint this far from every neighbour's


def body_gap(xy, face_yaw: float, squares) -> float:
    """Smallest gap (m, < 0 overlapping) between a cube set at ``xy`` at ``face_yaw`` and the ``squares``."""
    if not len(squares):
        return float("inf")
    sq = np.asarray(squares, float)
    return float(rect_gaps(np.repeat(block_square_at(xy, face_yaw)[None], len(sq), axis=0), sq).min())
# where the robot can still pick a block: (x range, y range) in world m, z below top + this
REACH_X = (-0.40, 0.06)
REACH_Y = (-0.36, 0.36)
REACH_Z_ABOVE = 0.12
# h1's fingertips while it waits at the handover pose: a segment across the tips (world xy), 11 cm
# in front of its palm center (the tips curl back a little). The robot cannot pick a block lying
# closer to it than H1_KEEP_OUT (its hand, coming down over the block, catches on h1's fingers:
# pick:timeout, again and again), so no block is laid out or put back there.
H1_FORWARD = np.array([np.cos(H1_YAW), np.sin(H1_YAW)])
H1_LEFT = np.array([-np.sin(H1_YAW), np.cos(H1_YAW)])
H1_FINGERTIPS = tuple(np.array(HANDOVER_POS[:2]) + 0.11 * H1_FORWARD + s * 0.03 * H1_LEFT for s in (-1.0, 1.0))
H1_KEEP_OUT = 0.075  # m, block center to h1's fingertip segment
FOREARM_LENGTH = 0.36  # m, h1's palm center to its elbow


def h1_fingertip_distance(xy) -> float:
    """Distance (m, in xy) from ``xy`` to h1's fingertips at the handover pose."""
    a, b = H1_FINGERTIPS
    p = np.asarray(xy, float)[:2]
    t = min(max(0.0, float(np.dot(p - a, b - a) / np.dot(b - a, b - a))), 1.0)  # (np.clip's value, a float)
    return norm(p - (a + t * (b - a)))


def near_h1_hand(xy) -> bool:
    """True where a block would lie too close to h1's waiting hand for the robot to pick it."""
    return h1_fingertip_distance(xy) < H1_KEEP_OUT


def away_from_h1_hand(xy) -> np.ndarray:
    """``xy`` (one point or an (n, 2) array) moved straight away from h1's fingertips to
    ``H1_KEEP_OUT`` where it lies closer (elsewhere as is)."""
    p = np.array(xy, float)[..., :2]
    a, b = H1_FINGERTIPS
    t = np.clip((p - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    q = a + t[..., None] * (b - a)
    d = np.linalg.norm(p - q, axis=-1, keepdims=True)
    u = np.where(d > 1e-9, (p - q) / np.maximum(d, 1e-9), H1_FORWARD)  # on the tips: toward the robot
    return np.where(d < H1_KEEP_OUT, q + H1_KEEP_OUT * u, p)


class BlockLayoutSampler(ObjectPositionSampler):
    """Uniform random block positions and yaws in a rectangle, at least ``spacing`` apart.

    Rejection sampling with a budget (``tries`` draws per block); when the budget runs out the
    block goes to the best spot seen (largest clearance), so sampling never hangs or fails on a
    crowded task. Blocks closer than ``spacing`` are then pushed apart (deterministic relaxation
    steps, no random numbers): on crowded tasks the best spots left about half the blocks closer
    than 6.5 cm to a neighbour, where the robot's fingers often failed to get around them.
    ``keep_out`` (optional): xy (a point or an (n, 2) array) -> xy moved out of a zone no block may
    lie in (identity outside it; draws inside are never used). Uses the generator given as ``rng``
    (the layout generator).
    """

    def __init__(self, name, mujoco_objects, center, half, z, spacing=0.07, tries=300, rng=None, keep_out=None):
        self.center = np.asarray(center, float)
        self.half = np.asarray(half, float)
        self.z = float(z)
        self.spacing = float(spacing)
        self.tries = int(tries)
        self.keep_out = keep_out
        super().__init__(name, mujoco_objects=mujoco_objects, ensure_object_boundary_in_range=False,
                         ensure_valid_placement=True, rng=rng)

    def sample(self, fixtures=None, reference=None, on_top=True):
        placed = OrderedDict()
        points = [np.asarray(p[0][:2]) for p in (fixtures or {}).values()]
        for obj in self.mujoco_objects:
            best, best_d = self.center, -1.0
            for _ in range(self.tries):
                xy = self.center + self.rng.uniform(-1.0, 1.0, 2) * self.half
                if self.keep_out is not None and np.any(self.keep_out(xy) != xy):
                    continue
                d = min((norm(xy - p) for p in points), default=np.inf)
                if d > best_d:
                    best, best_d = xy, d
                if d >= self.spacing:
                    break
            yaw = self.rng.uniform(0.0, 2 * np.pi)
            quat = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
            placed[obj.name] = (None, quat, obj)
            points.append(best)
        n_fixed = len(points) - len(placed)
        xy = self._spread(np.array(points, float).reshape(-1, 2), n_fixed)[n_fixed:]
        yaws = self._roomy_yaws(xy, [float(2 * np.arctan2(q[3], q[0])) for _, q, _ in placed.values()])
        for (name, (_, _, obj)), p, yaw in zip(list(placed.items()), xy, yaws):
            quat = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
            placed[name] = ((float(p[0]), float(p[1]), self.z), quat, obj)
        return placed

    @staticmethod
    def _roomy_yaws(xy: np.ndarray, yaws: list[float], passes: int = 2) -> list[float]:
        """Each block turned (deterministically, in order) to the yaw that leaves the robot's open
        fingers the most room between its neighbours: at random yaws 7.5 cm apart, a neighbour in a
        finger's way stopped the descent or the closing (pick:blocked / grasp_failed)."""
        yaws = list(yaws)
        for _ in range(passes):
            for k in range(len(xy)):
                others = [block_square_at(xy[j], yaws[j]) for j in range(len(xy)) if j != k]
                yaws[k] = roomiest_yaw(xy[k], others, start=yaws[k])
        return yaws

    def _spread(self, p: np.ndarray, n_fixed: int, iters: int = 300) -> np.ndarray:
        """Push points closer than ``spacing`` apart (the first ``n_fixed`` stay), within the
        rectangle and out of ``keep_out``."""
        lo, hi = self.center - self.half, self.center + self.half
        for _ in range(iters):
            d = p[:, None, :] - p[None, :, :]
            r = np.linalg.norm(d, axis=2)
            np.fill_diagonal(r, np.inf)
            over = np.clip(self.spacing - r, 0.0, None)
            if over.max(initial=0.0) < 5e-4:
                break
            push = (d / np.maximum(r, 1e-9)[..., None] * (0.5 * over)[..., None]).sum(axis=1)
            push[:n_fixed] = 0.0
            p = p.copy()
            p[n_fixed:] = np.clip(p[n_fixed:] + push[n_fixed:], lo, hi)
            if self.keep_out is not None:
                p[n_fixed:] = self.keep_out(p[n_fixed:])
        return p


def in_reach(pos) -> bool:
    """True where the robot can still pick a block lying at ``pos`` (world m)."""
    return (REACH_X[0] <= pos[0] <= REACH_X[1] and REACH_Y[0] <= pos[1] <= REACH_Y[1]
            and TABLE_TOP_Z - 0.01 < pos[2] < TABLE_TOP_Z + REACH_Z_ABOVE)


def layout_half_extent(n_blocks: int, spacing: float) -> np.ndarray:
    """Half extents (x, y) of block centers in the robot's area: the blue patch, widened for
    crowded tasks (the area grows with the number of blocks), less a block's half size."""
    scale = max(1.0, np.sqrt(n_blocks * spacing**2 / (4 * ROBOT_BLOCK_AREA_HALF[0] * ROBOT_BLOCK_AREA_HALF[1])))
    return np.array(ROBOT_BLOCK_AREA_HALF) * np.array([min(scale, 1.4), min(scale, 1.6)]) - BLOCK_HALF_SIZE


def forearm_clearance(spot_xy, point_xy, yaw: float | None = None) -> float:
    """Distance (m, xy) from ``point_xy`` to h1's hand and forearm while its hand is over ``spot_xy`` at ``yaw``
    (default h1's own yaw; the forearm runs from the hand away from the fingers, ``FOREARM_LENGTH`` long)."""
    a = np.asarray(spot_xy, float)[:2]
    b = a - FOREARM_LENGTH * (H1_FORWARD if yaw is None else np.array([np.cos(yaw), np.sin(yaw)]))
    p = np.asarray(point_xy, float)[:2]
    t = min(max(0.0, float(np.dot(p - a, b - a) / np.dot(b - a, b - a))), 1.0)  # (np.clip's value, a float)
    return norm(p - (a + t * (b - a)))


# h1's hand palm down over a block it sets on the table: the parts that reach below the block's top
# (fingertips, thumb, wrist, the forearm's first 5 cm), as (x, y, radius) in its palm-up hand frame
# (models/assets human_hand.xml; palm down, y is mirrored; the forearm's radius is its section at the
# block's top, as it rises toward the elbow). Set down between neighbours, its thumb and wrist pressed
# them 5-7 mm into the table; without the forearm, it went 7 mm into a neighbour behind the wrist.
H1_LOW_PARTS = np.array([
    (0.100, -0.029, 0.0085), (0.110, -0.029, 0.0085), (0.106, -0.0095, 0.0088), (0.116, -0.0095, 0.0088),
    (0.100, 0.0095, 0.0085), (0.110, 0.0095, 0.0085), (0.089, 0.028, 0.0075), (0.096, 0.028, 0.0075),
    (0.008, -0.062, 0.0095), (0.032, -0.074, 0.0095), (0.050, -0.078, 0.0095), (-0.060, 0.0, 0.030),
    (-0.085, 0.0, 0.027), (-0.110, 0.0, 0.021), (-0.130, 0.0, 0.014),
])
HAND_ROOM = 0.004  # m: those parts this far from a neighbouring block (taken as a disc of 1.2 half sizes)
# how far each of those parts reaches below the palm's surface, palm down (m, same order)
H1_LOW_DEPTH = np.array([0.030, 0.030, 0.034, 0.034, 0.030, 0.030, 0.023, 0.023,
                         0.003, 0.015, 0.031, 0.015, 0.013, 0.008, 0.004])
LET_GO_CLEAR = 0.005  # m: a part over a neighbour stays this far above its top when h1 lets go


def _low_parts_xy(spot_xy) -> np.ndarray:
    c, s_ = np.cos(H1_YAW), np.sin(H1_YAW)
    x, y = H1_LOW_PARTS[:, 0], -H1_LOW_PARTS[:, 1]
    return np.asarray(spot_xy, float)[:2] + np.stack([c * x - s_ * y, s_ * x + c * y], axis=1)


def let_go_height(spot_xy, others) -> float:
    """Block bottom above the table (m) from which h1's palm-down hand over ``spot_xy`` can let go
    with every part of it that is over a neighbour (within ``HAND_ROOM``) above that block's top;
    0 where none is (the hand can set the block down on the table)."""
    if len(others) == 0:
        return 0.0
    d = np.linalg.norm(_low_parts_xy(spot_xy)[:, None, :] - np.asarray(others, float)[None, :, :2], axis=2)
    over = np.any(d - H1_LOW_PARTS[:, 2:3] - 1.2 * BLOCK_HALF_SIZE < HAND_ROOM, axis=1)
    return float(np.max(H1_LOW_DEPTH[over], initial=-LET_GO_CLEAR) + LET_GO_CLEAR)


def hand_clearance(spot_xy, others) -> float:
    """Smallest gap (m) between h1's palm-down hand over ``spot_xy`` (its low parts) and the blocks
    centered at ``others`` (inf with none)."""
    if len(others) == 0:
        return float("inf")
    d = np.linalg.norm(_low_parts_xy(spot_xy)[:, None, :] - np.asarray(others, float)[None, :, :2], axis=2)
    return float(np.min(d - H1_LOW_PARTS[:, 2:3] - 1.2 * BLOCK_HALF_SIZE))


# where a put-back may go when the block area has no spot that keeps both the robot's fingers and h1's
# hand clear (crowded tasks: with 13 others, 300 draws in the area found none 8.5 cm from every block,
# and h1's fingers and wrist went 7-15 mm into neighbours): the area's center +- these half extents
# (x +-10 cm: at +-14 cm, a block put back at x -0.28 had h1's fingertips on the robot's pedestal, 105 N)
WIDE_HALF = (0.10, 0.27)
# a put-back this far from h1's fingertips where it can be: nearer, h1 steps back while the robot picks it
# (build_gym's H1_STEPS_BACK, 12 cm), 57 control steps of a 273-step game step
TIPS_CLEAR = 0.13


def cannot_beat(beat, d: float, room) -> bool:
    """Whether a spot short of spacing (center distance ``d`` counting shortfalls) has a key no larger
    than ``beat`` whatever its finger room: a spot meeting the spacing is already found, or a roomy one
    short of spacing at least as far (its key (0, 1, >= d) >= any (0, roomy, d))."""
    if beat is None:
        return False
    if beat[0] == 1:
        return True
    return FALLBACK_ROOM_FIRST and room is not None and len(beat) == 3 and beat[1] == 1 and beat[2] >= d


def spot_key(xy, others, avoid=(), room=None, prefer=(), tips=0.0, beat=None, known=None) -> tuple:
    """How good ``xy`` is as a put-back spot: (1, slack of h1's hand and of ``prefer``) where it meets
    the robot's needs (spacing, ``avoid``, finger room), else (0, center distance counting the
    shortfalls); larger is better, (1, >= 0) meets everything. ``None`` where no block may go, and
    (``beat``: the best key so far) where the key could not be larger than ``beat``: the finger room of
    a spot short of spacing (most of the cost of a draw in a full area) is then not computed. ``known``: (that
    center distance to ``others``, the finger room or None) already computed, as spot_batch.free_spot does."""
    if near_h1_hand(xy) or not in_reach([xy[0], xy[1], TABLE_TOP_Z + BLOCK_HALF_SIZE]):
        return None
    d = min((norm(xy - p) for p in others), default=np.inf) if known is None else known[0]
    for point, radius in avoid:  # as far inside the disc counts as that much too close to a block
        d = min(d, forearm_clearance(xy, point) - radius + MIN_SPACING)
    if d < MIN_SPACING and cannot_beat(beat, d, room):
        return None
    fingers = None
    if room is not None:  # as much short of finger room: that much too close
        room_m = best_grasp_room(xy, room[0], room[1]) if known is None or known[1] is None else known[1]
        fingers = room_m - ROOM_NEEDED
        if d >= MIN_SPACING:
            d = min(d, fingers + MIN_SPACING)
    # h1's hand only among spots good for the robot (traded against spacing, a put-back 5.5 cm from
    # a neighbour was pick:blocked, its finger pressing the neighbour 17 mm into the table)
    if d < MIN_SPACING:
        # short of spacing (a full area): first spots with room for the fingers, then the farthest (at
        # 6.4 cm from a neighbour with no finger room, the random policy's picks pressed it 10 mm into the table)
        # (finger room is looked for beside the block's faces only: a diagonal neighbour may overlap the
        # block itself, so a spot counts as roomy only with the block's footprint BODY_CLEAR from theirs)
        roomy = fingers is not None and fingers >= 0.0 and body_gap(xy, room[0], room[1]) >= BODY_CLEAR
        return (0, d) if not FALLBACK_ROOM_FIRST or fingers is None else (0, int(roomy), d)
    soft = [forearm_clearance(xy, point) - radius for point, radius in prefer]
    return (1, min([hand_clearance(xy, others) - HAND_ROOM, h1_fingertip_distance(xy) - tips] + soft))


def free_spot(rng: np.random.Generator, others, avoid=None, half=None, room=None, prefer=(), wide=None,
              tips=0.0) -> np.ndarray:
    """A spot (x, y) of the robot's block area (half extents ``half``, default the blue patch) at least
    ``MIN_SPACING`` from every point of ``others``, clear of h1's hand, (``avoid``: (xy, radius)) with
    h1's hand and forearm over it at least ``radius`` from ``xy``, and (``room``: (face yaw, neighbour
    footprints)) with ``ROOM_NEEDED`` for the robot's open fingers around a block set there at that
    yaw, and h1's palm-down hand clear of ``others`` (``HAND_ROOM``); the best of ``FREE_SPOT_TRIES``
    draws when none is (budgeted). ``avoid`` may also be a list of such (xy, radius) pairs; ``prefer``:
    more of them, kept like h1's hand clearance, only among spots that meet the rest (:func:`spot_key`).
    ``wide`` (half extents): where none of the area meets everything, as many draws again over this
    wider area around the same center, and the better of the two. ``tips``: kept like h1's hand clearance,
    the distance from h1's waiting fingertips (a block near them has h1 step back while the robot picks it).
    ``SPOT_BATCH``: the same spot and generator state from spot_batch.free_spot (draws scored by chunks)."""
    if SPOT_BATCH:
        from hhrc_suite.environments import spot_batch
        return spot_batch.free_spot(rng, others, avoid, half, room, prefer, wide, tips)
    avoid = [] if avoid is None else [avoid] if np.isscalar(avoid[1]) else list(avoid)
    center = np.array(ROBOT_BLOCK_AREA_CENTER, float)
    half = np.array(ROBOT_BLOCK_AREA_HALF, float) - BLOCK_HALF_SIZE if half is None else np.asarray(half, float)
    best, best_key = center, (-1, -np.inf)
    for area in [half] + ([] if wide is None else [np.maximum(half, np.asarray(wide, float))]):
        if best_key[0] == 1 and best_key[1] >= 0.0:
            break
        for _ in range(FREE_SPOT_TRIES):
            xy = center + rng.uniform(-1.0, 1.0, 2) * area
            key = spot_key(xy, others, avoid, room, prefer, tips, beat=best_key if SPOT_KEY_LAZY else None)
            if key is not None and key > best_key:
                best, best_key = xy, key
            if best_key[0] == 1 and best_key[1] >= 0.0:
                break
    return best
