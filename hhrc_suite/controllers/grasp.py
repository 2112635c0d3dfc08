"""``pick``: a top-down grasp sized from the gripper's measured geometry, and the pre-pick width check."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from hhrc_suite.controllers.arm import ArmHandle
from hhrc_suite.controllers.geometry import fold_yaw, object_yaw
from hhrc_suite.controllers.gripper_model import (
    collision_geoms, extra_close_steps, geom_corners, geom_points, geoms_under, held_gaps, object_extent, object_width,
    open_gripper_gap, pad_gap,
)
from hhrc_suite.controllers.reachability import cartesian_path_gap, grasp_tilt, pitched
from hhrc_suite.controllers.results import GRASP_FAILED, GRASP_SLIPPED, OK, UNSTABLE, OnStep, PrimitiveResult
from hhrc_suite.controllers.runner import SETTLE_SPEED, HoldWatch, Runner, Target
from hhrc_suite.robosuite_internals import mj_data, mj_model

FIT_MARGIN = 0.004  # m: the object must be this much narrower than the open gap, wider than the closed one
FLOOR_CLEARANCE = 0.006  # m: the fingertips stay this far above the object's bottom (the table)
APPROACH_MARGIN = 0.005  # m: fingertips this far above the object's top before the final descent
NARROWER = 0.005  # m: two grasp widths differing by more than this: take the narrower
CLEAR_ENOUGH = 0.06  # m: open fingertips this far from a neighbour's center keep the default grasp yaw
NUDGE_LIMIT = 0.04  # m: the descent follows a nudged object at most this far
PRESHAPE_SLACK = 0.015  # m a side: fingers opening more than twice this beyond the object open to about this
OPEN_AGAIN = 0.003  # m: pads this close to their open gap count as open
OWN_PENETRATION = 1e-4  # m: the open gripper over a grasp must not reach deeper into the object's other parts ...
NEIGHBOUR_DEPTH = 0.01  # m: an open gripper reaching deeper into a neighbour at the grasp lands on it
SHIFT_STEP, SHIFT_MAX = 0.004, 0.032  # m: ... the grasp point moved along the part in these steps for it
PAD_INSET = 0.002  # m: ... with a pad of each side this far inside the grasped part's ends
WIDE_SLACK = 0.004  # m a side: fingers that must open wider than usual for an object open this far beyond it
# the final descent counts a swing along any one axis (Runner.servo per_axis): the Panda's grip site swung 16-28 mm
# sideways in 3 steps, its torques clipped, the arm near a wrist singularity (the Jacobian's smallest singular value
# 0.015, 0.13-0.17 on other descents), and its palm came 3.5 mm into the block's top (task seed 4 task 7)
DESCENT_SWING = True
KEEP_CLEAR_GAP = 0.03  # m: the approach's straight way keeps the robot this far from ``keep_clear`` geoms


@dataclass
class GraspCheck:
    """Whether the gripper can hold an object across its closing axis (widths in m)."""

    ok: bool
    width: float
    open_width: float
    closed_width: float
    why: str = ""


def can_grasp(env, obj=None, geoms=None, target_pos=None, yaw: Optional[float] = None, robot_index: int = 0,
              arm: Optional[str] = None) -> GraspCheck:
    """Compare the object's width along the closing axis (at grasp yaw ``yaw``, None: the current one)
    with how wide the gripper opens and how narrow it closes on nothing (measured from the model)."""
    h = ArmHandle(env, robot_index, arm)
    tgt = Target(env, obj, geoms)
    names = tgt.geom_names
    if not names:
        raise ValueError("can_grasp needs the object (obj=) or its geom names (geoms=)")
    point = np.asarray(target_pos if target_pos is not None else tgt.pos, float)
    w = object_width(env, names, point, h.closing_dir(h.top_down(yaw)))
    s = h.spec
    wide = max(s.open_width, s.wide_width)  # with "open" kept on until the pads stop (the Jaco: 95 mm)
    if w >= wide - FIT_MARGIN:
        return GraspCheck(False, w, wide, s.closed_width,
                          f"object {w * 1e3:.0f} mm wide, gripper opens {wide * 1e3:.0f} mm")
    if w <= s.closed_width + FIT_MARGIN:
        return GraspCheck(False, w, wide, s.closed_width,
                          f"object {w * 1e3:.0f} mm wide, gripper closes to {s.closed_width * 1e3:.0f} mm")
    return GraspCheck(True, w, wide, s.closed_width)


def _open_wide(run: Runner, h: ArmHandle, above, mat, width: float) -> str:
    """Over an object that fits only between fingers opened wider than ``open_width`` (a slow command
    ramp: the Jaco's 58 mm after the usual opening, PickPlaceCan's 57 mm can), keep opening there until
    the pads are 2 x WIDE_SLACK wider than the object (ok), at most the measured opening time
    (grasp_failed)."""
    need = width + 2 * WIDE_SLACK
    gap = lambda: pad_gap(run.env, h.robot_index, h.arm)  # noqa: E731
    if gap() >= need:
        return OK
    opened = run.hold(above, mat, -1.0, h.spec.wide_steps + 10, "open", until=lambda: gap() >= need)
    return OK if opened == OK else GRASP_FAILED


def _free_bodies_near(env, tgt: Target, point, radius: float = 0.2) -> list[int]:
    """Body ids of the other loose objects (bodies on a free joint) near ``point``: what open fingers can hit."""
    m, d = env.sim.model, env.sim.data
    out = []
    for j in np.flatnonzero(m.jnt_type == 0):  # mjJNT_FREE
        b = int(m.jnt_bodyid[j])
        if b != tgt.body_id and np.linalg.norm(d.body_xpos[b][:2] - point[:2]) < radius:
            out.append(b)
    return out


def _off_neighbours(env, h: ArmHandle, tgt: Target, point, yaw: float, other: float, bodies) -> float:
    """``yaw``, unless the open gripper (its measured open shape) at the grasp reaches into a neighbouring
    object (``bodies``) there, deeper than NEIGHBOUR_DEPTH: then the first of ``other``, ``yaw`` and ``other``
    turned half a turn (the nearer way for the wrist) where it does not, or else the one where it reaches
    least deep. The room check above looks along the closing axis only; the Jaco's index and pinky sit 22 mm
    either side of it, its thumb on the other side between them, and in Stack (seed 11, layout 22) the index
    came down 16 mm deep on cube B 7.3 cm away (``blocked``); the quarter turn 23 mm, the half turns clear.
    Less deep, a finger brushes the neighbour's edge (seed 11, layout 27: 5.6 mm, a pick that succeeds; turned
    half a turn instead, the wrist's 3 rad turn and the close ran out of steps)."""
    m = mj_model(env.sim)
    geoms = [g for g in range(m.ngeom)
             if int(m.geom_bodyid[g]) in bodies and (m.geom_contype[g] or m.geom_conaffinity[g])]
    z = _grasp_heights(env, h, tgt, float(point[2]), None, None)[0]
    pad = np.array([point[0], point[1], z])

    def gap(y: float) -> float:
        mat = h.top_down(y)
        return open_gripper_gap(env, h.spec, h.site_target(pad, mat), mat, geoms)

    best, deepest = yaw, gap(yaw)
    if deepest >= -NEIGHBOUR_DEPTH:
        return yaw
    now = h.yaw()
    for y in (other, fold_yaw(yaw + np.pi, now, 2 * np.pi), fold_yaw(other + np.pi, now, 2 * np.pi)):
        g = gap(y)
        if g >= -NEIGHBOUR_DEPTH:
            return y
        if g > deepest:
            best, deepest = y, g
    return best


def clear_yaw(env, h: ArmHandle, tgt: Target, point, base: float) -> float:
    """Of an object's two face-aligned grasps (``base`` and a quarter turn from it, the smaller wrist
    turn): the one across the narrower side if they differ, else the one whose open fingers keep more
    room to neighbouring objects (base if both have CLEAR_ENOUGH), unless the open gripper reaches into a
    neighbour there and less at the other (:func:`_off_neighbours`)."""
    turn = base - h.yaw()
    alt = base + (np.pi / 2 if turn <= 0 else -np.pi / 2)
    names = tgt.geom_names
    if names:  # an oblong part (a nut's handle): close across its narrow side
        w_base, w_alt = (object_width(env, names, point, h.closing_dir(h.top_down(y))) for y in (base, alt))
        if abs(w_base - w_alt) > NARROWER:
            return base if w_base < w_alt else alt
    bodies = _free_bodies_near(env, tgt, point)
    if not bodies:
        return base
    others = [np.array(env.sim.data.body_xpos[b][:2]) for b in bodies]
    reach = 0.5 * h.spec.open_width + 0.01

    def room(yaw: float) -> float:
        a = h.closing_dir(h.top_down(yaw))[:2]
        a = a / max(np.linalg.norm(a), 1e-9)
        tips = [point[:2] + t * reach * a for t in (-1.0, 1.0)]
        return min(float(np.linalg.norm(p - o)) for p in tips for o in others)

    r_base, r_alt = room(base), room(alt)
    yaw, other = (base, alt) if r_base >= CLEAR_ENOUGH or r_base >= r_alt else (alt, base)
    return _off_neighbours(env, h, tgt, point, yaw, other, bodies) if tgt.geom_names else yaw


def _spread_axis(h: ArmHandle, mat) -> np.ndarray:
    """The horizontal unit axis across the closing axis of grip frame ``mat``: along which the fingers of
    one side spread (the Jaco's index and pinky)."""
    spread = np.cross(h.closing_dir(mat), [0.0, 0.0, 1.0])
    return spread / max(np.linalg.norm(spread), 1e-9)


def _pads_on_part(env, h: ArmHandle, part, pad, mat) -> bool:
    """Whether, with the pad center at ``pad`` and grip frame ``mat``, a finger pad of each side lies over the
    grasped part (geom ids) along the horizontal axis across the closing axis, PAD_INSET inside its ends."""
    m, d = mj_model(env.sim), mj_data(env.sim)
    g, s = h.gripper, h.spec
    spread = _spread_axis(h, mat)
    proj = np.concatenate([geom_points(m, d, i) for i in part]) @ spread
    lo, hi = proj.min() + PAD_INSET, proj.max() - PAD_INSET
    site = h.site_target(pad, mat)
    where = {gid: site + mat @ pos for gid, pos, _ in s.open_geoms}
    for side in ("left_fingerpad", "right_fingerpad"):
        ids = [i for i in collision_geoms(env, g.important_geoms[side]) if i in where]
        if not any(lo <= float(where[i] @ spread) <= hi for i in ids):
            return False
    return True


def clear_of_own_parts(env, h: ArmHandle, tgt: Target, point, yaw: float) -> tuple[np.ndarray, float, float]:
    """(grasp point, yaw, shift in m): as given if the open gripper (its measured open shape), with its pads
    at ``point``, does not reach into the object's other parts (its collision geoms not under the point: a
    nut's ring round its handle; deeper than OWN_PENETRATION); else the point moved by the smallest shift
    (SHIFT_STEP steps, at most SHIFT_MAX, either way) along the horizontal axis across the closing axis, at
    ``yaw`` or turned half a turn, that does not, with a finger pad of each side still over the grasped part
    (PAD_INSET inside its ends); as given if none does. A one-part object (a cube) is never moved. The
    Jaco's index and pinky sit 22 mm either side of its pad center: over NutAssemblySquare's handle site
    (1 cm outside the ring) one came down 9 mm into the ring and the fingers closed along it
    (grasp_failed); 24 mm further out the thumb pad is 2.8 mm inside the handle's end and the index clear."""
    ids = collision_geoms(env, tgt.geom_names)
    part = geoms_under(env, ids, point)
    others = [i for i in ids if i not in part]
    if not part or not others:
        return np.asarray(point, float), yaw, 0.0
    z = _grasp_heights(env, h, tgt, float(point[2]), None, None)[0]
    for k in range(int(round(SHIFT_MAX / SHIFT_STEP)) + 1):
        for shift in ((0.0,) if k == 0 else (k * SHIFT_STEP, -k * SHIFT_STEP)):
            for y in (yaw, yaw + np.pi):
                mat = h.top_down(y)
                spread = _spread_axis(h, mat)
                p = np.asarray(point, float) + shift * np.sign(spread[np.argmax(np.abs(spread))]) * spread
                pad = np.array([p[0], p[1], z])
                if not _pads_on_part(env, h, part, pad, mat):
                    continue
                if open_gripper_gap(env, h.spec, h.site_target(pad, mat), mat, others) > -OWN_PENETRATION:
                    return p, y, shift
    return np.asarray(point, float), yaw, 0.0


class Preshape:
    """The gripper command on the way down to a grasp: open (-1), or, for fingers that open far wider
    than the object (more than 2 x PRESHAPE_SLACK a side), open, then close for the k steps whose held
    gap (:func:`held_gaps`, measured) is the narrowest that leaves PRESHAPE_SLACK a side, then hold (0).
    Fully open, the Robotiq140's tips (125 mm apart over a 45 mm block) reached a neighbour 8 cm away
    and tipped it over. ``width``: the object's whole extent along the closing axis, every part of it
    the fingers come down beside (sized by the grasped part alone, the Robotiq140 opened to 65 mm over
    NutAssemblySquare's 32 mm handle and its fingertips came down on the nut's ring side 2 cm away)."""

    def __init__(self, env, h: ArmHandle, width: Optional[float]):
        self.env, self.h, self.k, self.sent, self.waited, self.last = env, h, 0, 0, 0, None
        self.gap = h.spec.open_width
        if width is None or h.spec.open_width - width <= 4 * PRESHAPE_SLACK:
            return
        gaps = held_gaps(env, h.robot_index, h.arm)
        fits = [k for k in range(1, len(gaps)) if gaps[k] >= width + 2 * PRESHAPE_SLACK]
        if fits:
            self.k = max(fits)
            self.gap = gaps[self.k]

    @property
    def active(self) -> bool:
        return self.k > 0

    def __call__(self) -> float:
        if self.waited is not None:  # open first: the held gaps are measured from a fully open command
            self.waited += 1
            cmd = np.array(self.h.gripper.current_action, float)
            ramping = self.last is None or not np.allclose(cmd, self.last)
            self.last = cmd
            wide = pad_gap(self.env, self.h.robot_index, self.h.arm) >= self.h.spec.open_width - OPEN_AGAIN
            if (ramping or not wide) and self.waited <= self.h.spec.close_steps + 10:
                return -1.0
            self.waited = None
        if self.sent < self.k:
            self.sent += 1
            return 1.0
        return 0.0


def _vertical_extent(env, names) -> tuple[float, float]:
    m, d = mj_model(env.sim), mj_data(env.sim)
    ids = [env.sim.model.geom_name2id(n) for n in names]
    z = np.concatenate([geom_corners(m, d, i)[:, 2] for i in ids])
    return float(z.min()), float(z.max())


def _grasp_heights(env, h: ArmHandle, tgt: Target, grasp_z: float, approach_height, clear_height):
    """Pad-center z of the grasp (fingertips above the floor), the approach and the clearance heights."""
    s = h.spec
    if tgt.geom_names:
        bottom, top = _vertical_extent(env, tgt.geom_names)
        grasp_z = max(grasp_z, bottom + s.tip_depth + FLOOR_CLEARANCE)
        auto = max(0.03, top + s.tip_depth + APPROACH_MARGIN - grasp_z)
    else:
        auto = max(0.035, s.tip_depth + APPROACH_MARGIN)
    approach = auto if approach_height is None else approach_height
    clear = approach + 0.025 if clear_height is None else clear_height
    return grasp_z, approach, clear


def _grasp_yaw(env, h: ArmHandle, tgt: Target, run: Runner, target_pos, yaw, check_width: bool):
    """(grasp point, yaw): the yaw (default: :func:`clear_yaw`), and point and yaw moved clear of the object's
    other parts (:func:`clear_of_own_parts`, ``info["grasp_shift"]``, m, and ``info["grasp_turned"]``)."""
    if yaw is None and tgt.known:
        yaw = clear_yaw(env, h, tgt, target_pos, fold_yaw(object_yaw(tgt.xmat), h.yaw()))
    if yaw is not None and tgt.known and check_width:
        target_pos, turned, shift = clear_of_own_parts(env, h, tgt, target_pos, yaw)
        if turned != yaw or shift:
            run.info["grasp_shift"], run.info["grasp_turned"] = round(float(shift), 4), turned != yaw
        yaw = turned
    return target_pos, yaw


def _off_center(env, tgt: Target, pad, closing_dir) -> float:
    """How far (m) along the closing axis the grasp point ``pad`` lies from a one-geom object's center (a cramped
    cube's moved grasp, ``grasp_room.roomier_grasp``): the near open pad has that much less room beside it."""
    ids = collision_geoms(env, tgt.geom_names)
    if len(ids) != 1:
        return 0.0
    a = np.asarray(closing_dir, float)[:2]
    off = np.asarray(pad)[:2] - env.sim.data.geom_xpos[ids[0]][:2]
    return abs(float(np.dot(off, a / max(np.linalg.norm(a), 1e-9))))


def _follower(tgt: Target) -> Callable[[np.ndarray], np.ndarray]:
    """Shifts a target by the object's xy displacement since now (at most NUDGE_LIMIT)."""
    obj_start = tgt.pos if tgt.known else None

    def follow(p: np.ndarray) -> np.ndarray:
        if obj_start is None:
            return p
        dxy = tgt.pos[:2] - obj_start[:2]
        n = float(np.linalg.norm(dxy))
        if n > NUDGE_LIMIT:
            dxy *= NUDGE_LIMIT / n
        return p + np.array([dxy[0], dxy[1], 0.0])

    return follow


def _tilted(h: ArmHandle, run: Runner, pad, heights, mat):
    """``mat``, pitched about the closing axis where top-down is out of the joint ranges at the grasp point ``pad``
    or ``heights`` above it (a point near the base); the tilt in ``run.info["tilt"]`` (deg)."""
    tilt = grasp_tilt(h, [pad + np.array([0.0, 0.0, dz]) for dz in heights], mat)
    if tilt != 0.0:
        mat = pitched(mat, h.closing_dir(mat), tilt)
        run.info["tilt"] = round(float(np.rad2deg(tilt)), 1)
    return mat


def _preshaped(env, h: ArmHandle, run: Runner, tgt: Target, fit, mat) -> tuple[Preshape, object]:
    """The :class:`Preshape` for the object's extent (only where its width was checked) and the gripper command on
    the way down (the preshape where it is active, else open, -1); the preshape's gap in ``run.info``."""
    shape = Preshape(env, h, object_extent(env, tgt.geom_names, h.closing_dir(mat)) if fit is not None else None)
    if shape.active:
        run.info["preshape_gap"] = round(shape.gap, 4)
    return shape, (shape if shape.active else -1.0)


def pick(env, target_pos, obj=None, geoms=None, body: Optional[str] = None, yaw: Optional[float] = None,
         approach_height: Optional[float] = None, clear_height: Optional[float] = None, lift_height: float = 0.08,
         pos_tol: float = 0.006, ori_tol: float = 0.08, via_tol: float = 0.02, close_steps: Optional[int] = None,
         grasp_depth: float = 0.0, max_steps: Optional[int] = None, on_step: OnStep = None, robot_index: int = 0,
         arm: Optional[str] = None, check_width: bool = True, keep_clear=()) -> PrimitiveResult:
    """Grasp an object top-down at ``target_pos`` (the grasp point, world) and lift it.

    Which object: ``obj`` (a robosuite ``MujocoObject``: grasp checked with its contact geoms,
    yaw read from its body) or ``geoms`` (names) and ``body`` (name). ``yaw``: the grasp yaw
    (default: the object's yaw folded around the gripper's current yaw). The finger pads' center,
    not the grip site, goes to the grasp point (lifted so the fingertips clear the object's bottom).
    Phases: over the object at ``clear_height`` (default: approach + 2.5 cm), down to
    ``approach_height`` above the grasp point (default: fingertips 5 mm over the object's top),
    down to the grasp point, close until the grasp holds or the fingers stop (at most
    ``close_steps``, default: the measured closing time + 10, plus the steps of the gripper's command
    ramp beyond the opening that time was measured from: :func:`extra_close_steps`), lift by ``lift_height``.
    ``max_steps`` defaults to 70 + the measured closing time (+ the same extra steps). ``check_width``: first refuse
    (grasp_failed, ``info["why"]``) an object that does not fit the gripper (:func:`can_grasp`). ``keep_clear``:
    geoms (a person's hand) the approach keeps clear of (:func:`_clear_height_for`). Reasons: ok, timeout, blocked,
    grasp_failed, grasp_slipped, unstable.
    """
    h = ArmHandle(env, robot_index, arm)
    tgt = Target(env, obj, geoms, body)
    run = Runner(env, h, 70 + h.spec.close_steps if max_steps is None else max_steps, on_step)
    target_pos = np.asarray(target_pos, float) - np.array([0.0, 0.0, float(grasp_depth)])
    target_pos, yaw = _grasp_yaw(env, h, tgt, run, target_pos, yaw, check_width)
    mat = h.top_down(yaw)
    fit = None
    if check_width and tgt.geom_names:
        fit = can_grasp(env, tgt.obj, tgt.geoms, target_pos, yaw, robot_index, arm)
        if not fit.ok:
            return run.result(GRASP_FAILED, why=fit.why, width=fit.width)
    z, approach_height, clear_height = _grasp_heights(env, h, tgt, target_pos[2], approach_height, clear_height)
    pad = np.array([target_pos[0], target_pos[1], z])
    mat = _tilted(h, run, pad, (0.0, approach_height, clear_height, lift_height), mat)
    grasp = h.site_target(pad, mat)
    clear_height = _clear_height_for(env, h, run, grasp, mat, approach_height, clear_height, keep_clear)
    follow = _follower(tgt)
    shape, opened = _preshaped(env, h, run, tgt, fit, mat)
    # over the object, line up as tightly as the room between the open fingers and the object needs
    slack = (0.5 * (shape.gap - fit.width) - _off_center(env, tgt, pad, h.closing_dir(mat)) if fit is not None
             else via_tol)
    line_up = float(np.clip(0.5 * slack, pos_tol, via_tol))
    reason, err = _approach(run, h, grasp, mat, approach_height, clear_height, via_tol, ori_tol, follow, line_up,
                            opened)
    if reason != OK:
        return run.result(reason, err)
    if fit is not None and fit.width >= h.spec.open_width - FIT_MARGIN:
        if _open_wide(run, h, follow(grasp) + np.array([0.0, 0.0, approach_height]), mat, fit.width) != OK:
            return run.result(GRASP_FAILED, why=f"fingers opened to {pad_gap(env, robot_index, arm) * 1e3:.0f} mm",
                              width=fit.width)
    grasp = follow(grasp)
    reason, err = run.servo(grasp, mat, opened, pos_tol, ori_tol, "descend", settle_speed=SETTLE_SPEED,
                            per_axis=DESCENT_SWING)
    if reason != OK:
        return run.result(reason, err)
    # closing counts from where the fingers are: the extra opening a slow ramp reached on a long approach
    extra = extra_close_steps(env, robot_index, arm)
    if extra:
        run.info["extra_close_steps"] = extra
        if max_steps is None:
            run.max_steps += extra
    budget = h.spec.close_steps + 10 + extra if close_steps is None else close_steps
    reason = run.close(grasp, mat, budget, lambda: tgt.grasped(h))
    if reason == UNSTABLE:
        return run.result(reason)
    if reason != OK:
        return run.result(GRASP_FAILED if tgt.geoms is not None else reason, float(np.linalg.norm(grasp - h.eef_pos)))

    watch = HoldWatch(tgt, h)

    def still_held() -> Optional[str]:
        return GRASP_SLIPPED if watch.lost() else None

    lift = grasp + np.array([0.0, 0.0, lift_height])
    reason, err = run.servo(lift, mat, 1.0, via_tol, 2 * ori_tol, "lift", check=still_held,
                            ignore=tuple(tgt.geom_names))
    return run.result(reason, err)


def _clear_height_for(env, h: ArmHandle, run: Runner, grasp, mat, approach_height: float, clear_height: float,
                      keep_clear) -> float:
    """``clear_height``, or the grip site's height now over ``grasp`` if the approach's straight way (to
    ``clear_height`` over the grasp, then down to ``approach_height``) brings the robot (arm or gripper) within
    KEEP_CLEAR_GAP of the ``keep_clear`` geoms (:func:`cartesian_path_gap`): the gripper then goes over at
    the height it starts from and comes down over the object (``info["kept_clear"]``: the gap that way
    and the other, m). From its home pose the Panda's approach went diagonally down past h1's waiting hand
    toward a block 12 cm from its fingertips and its hand came down on h1's ring and little fingers (85-88 N)."""
    if not keep_clear:
        return clear_height
    ids = [env.sim.model.geom_name2id(g) if isinstance(g, str) else int(g) for g in keep_clear]
    above = grasp + np.array([0.0, 0.0, approach_height])
    high = grasp + np.array([0.0, 0.0, max(approach_height, clear_height)])
    gap = cartesian_path_gap(h, [(high, mat), (above, mat)], ids)
    start = float(h.eef_pos[2] - grasp[2])
    if gap >= KEEP_CLEAR_GAP or start <= max(approach_height, clear_height):
        return clear_height
    over = grasp + np.array([0.0, 0.0, start])
    run.info["kept_clear"] = [round(gap, 4), round(cartesian_path_gap(h, [(over, mat), (above, mat)], ids), 4)]
    return start


def _approach(run: Runner, h: ArmHandle, grasp, mat, approach_height, clear_height, via_tol, ori_tol, follow, line_up,
              opened=-1.0):
    """Over the object high enough that the fingers clear it and its neighbours while the wrist turns
    (at approach height they can knock it away), then down to the approach height."""
    above = grasp + np.array([0.0, 0.0, approach_height])
    high = grasp + np.array([0.0, 0.0, max(approach_height, clear_height)])
    if clear_height > approach_height and h.eef_pos[2] > above[2] + via_tol:
        reason, err = run.servo(high, mat, opened, via_tol, ori_tol, "approach")
        if reason != OK:
            return reason, err
        return run.servo(follow(above), mat, opened, line_up, ori_tol, "lower")
    return run.servo(above, mat, opened, line_up, ori_tol, "approach")
