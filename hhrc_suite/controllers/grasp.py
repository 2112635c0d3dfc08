"""``pick``: a top-down grasp sized from the gripper's measured geometry, and the pre-pick width check."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from hhrc_suite.controllers.arm import ArmHandle
from hhrc_suite.controllers.geometry import fold_yaw, object_yaw
from hhrc_suite.controllers.gripper_model import geom_corners, held_gaps, object_extent, object_width, pad_gap
from hhrc_suite.controllers.reachability import grasp_tilt, pitched
from hhrc_suite.controllers.results import GRASP_FAILED, GRASP_SLIPPED, OK, UNSTABLE, OnStep, PrimitiveResult
from hhrc_suite.controllers.runner import SETTLE_SPEED, HoldWatch, Runner, Target

FIT_MARGIN = 0.004  # m: the object must be this much narrower than the open gap, wider than the closed one
FLOOR_CLEARANCE = 0.006  # m: the fingertips stay this far above the object's bottom (the table)
APPROACH_MARGIN = 0.005  # m: fingertips this far above the object's top before the final descent
NARROWER = 0.005  # m: two grasp widths differing by more than this: take the narrower
CLEAR_ENOUGH = 0.06  # m: open fingertips this far from a neighbour's center keep the default grasp yaw
NUDGE_LIMIT = 0.04  # m: the descent follows a nudged object at most this far
PRESHAPE_SLACK = 0.015  # m a side: fingers opening more than twice this beyond the object open to about this
OPEN_AGAIN = 0.003  # m: pads this close to their open gap count as open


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
    if w >= s.open_width - FIT_MARGIN:
        return GraspCheck(False, w, s.open_width, s.closed_width, f"object {w * 1e3:.0f} mm wide, gripper opens {s.open_width * 1e3:.0f} mm")
    if w <= s.closed_width + FIT_MARGIN:
        return GraspCheck(False, w, s.open_width, s.closed_width, f"object {w * 1e3:.0f} mm wide, gripper closes to {s.closed_width * 1e3:.0f} mm")
    return GraspCheck(True, w, s.open_width, s.closed_width)


def _free_bodies_near(env, tgt: Target, point, radius: float = 0.2) -> list[np.ndarray]:
    """xy of the other loose objects (bodies on a free joint) near ``point``: what open fingers can hit."""
    m, d = env.sim.model, env.sim.data
    out = []
    for j in np.flatnonzero(m.jnt_type == 0):  # mjJNT_FREE
        b = int(m.jnt_bodyid[j])
        if b != tgt.body_id and np.linalg.norm(d.body_xpos[b][:2] - point[:2]) < radius:
            out.append(np.array(d.body_xpos[b][:2]))
    return out


def clear_yaw(env, h: ArmHandle, tgt: Target, point, base: float) -> float:
    """Of an object's two face-aligned grasps (``base`` and a quarter turn from it, the smaller wrist
    turn): the one across the narrower side if they differ, else the one whose open fingers keep more
    room to neighbouring objects (base if both have CLEAR_ENOUGH)."""
    turn = base - h.yaw()
    alt = base + (np.pi / 2 if turn <= 0 else -np.pi / 2)
    names = tgt.geom_names
    if names:  # an oblong part (a nut's handle): close across its narrow side
        w_base, w_alt = (object_width(env, names, point, h.closing_dir(h.top_down(y))) for y in (base, alt))
        if abs(w_base - w_alt) > NARROWER:
            return base if w_base < w_alt else alt
    others = _free_bodies_near(env, tgt, point)
    if not others:
        return base
    reach = 0.5 * h.spec.open_width + 0.01

    def room(yaw: float) -> float:
        a = h.closing_dir(h.top_down(yaw))[:2]
        a = a / max(np.linalg.norm(a), 1e-9)
        tips = [point[:2] + t * reach * a for t in (-1.0, 1.0)]
        return min(float(np.linalg.norm(p - o)) for p in tips for o in others)

    r_base, r_alt = room(base), room(alt)
    return base if r_base >= CLEAR_ENOUGH or r_base >= r_alt else alt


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
    m, d = env.sim.model._model, env.sim.data._data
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


def pick(env, target_pos, obj=None, geoms=None, body: Optional[str] = None, yaw: Optional[float] = None,
         approach_height: Optional[float] = None, clear_height: Optional[float] = None, lift_height: float = 0.08,
         pos_tol: float = 0.006, ori_tol: float = 0.08, via_tol: float = 0.02, close_steps: Optional[int] = None,
         grasp_depth: float = 0.0, max_steps: Optional[int] = None, on_step: OnStep = None, robot_index: int = 0,
         arm: Optional[str] = None, check_width: bool = True) -> PrimitiveResult:
    """Grasp an object top-down at ``target_pos`` (the grasp point, world) and lift it.

    Which object: ``obj`` (a robosuite ``MujocoObject``: grasp checked with its contact geoms,
    yaw read from its body) or ``geoms`` (names) and ``body`` (name). ``yaw``: the grasp yaw
    (default: the object's yaw folded around the gripper's current yaw). The finger pads' center,
    not the grip site, goes to the grasp point (lifted so the fingertips clear the object's bottom).
    Phases: over the object at ``clear_height`` (default: approach + 2.5 cm), down to
    ``approach_height`` above the grasp point (default: fingertips 5 mm over the object's top),
    down to the grasp point, close until the grasp holds or the fingers stop (at most
    ``close_steps``, default: the measured closing time + 10), lift by ``lift_height``.
    ``max_steps`` defaults to 70 + the measured closing time. ``check_width``: first refuse
    (grasp_failed, ``info["why"]``) an object that does not fit the gripper (:func:`can_grasp`).
    Reasons: ok, timeout, blocked, grasp_failed, grasp_slipped, unstable.
    """
    h = ArmHandle(env, robot_index, arm)
    tgt = Target(env, obj, geoms, body)
    run = Runner(env, h, 70 + h.spec.close_steps if max_steps is None else max_steps, on_step)
    target_pos = np.asarray(target_pos, float) - np.array([0.0, 0.0, float(grasp_depth)])
    if yaw is None and tgt.known:
        yaw = clear_yaw(env, h, tgt, target_pos, fold_yaw(object_yaw(tgt.xmat), h.yaw()))
    mat = h.top_down(yaw)
    fit = None
    if check_width and tgt.geom_names:
        fit = can_grasp(env, tgt.obj, tgt.geoms, target_pos, yaw, robot_index, arm)
        if not fit.ok:
            return run.result(GRASP_FAILED, why=fit.why, width=fit.width)
    z, approach_height, clear_height = _grasp_heights(env, h, tgt, target_pos[2], approach_height, clear_height)
    pad = np.array([target_pos[0], target_pos[1], z])
    # top-down out of the joint ranges (a point near the base): pitch about the closing axis
    tilt = grasp_tilt(h, [pad + np.array([0.0, 0.0, dz]) for dz in (0.0, approach_height, clear_height, lift_height)], mat)
    if tilt != 0.0:
        mat = pitched(mat, h.closing_dir(mat), tilt)
        run.info["tilt"] = round(float(np.rad2deg(tilt)), 1)
    grasp = h.site_target(pad, mat)
    obj_start = tgt.pos if tgt.known else None

    def follow(p: np.ndarray) -> np.ndarray:
        # shift a target by the object's xy displacement since the start (bounded)
        if obj_start is None:
            return p
        dxy = tgt.pos[:2] - obj_start[:2]
        n = float(np.linalg.norm(dxy))
        if n > NUDGE_LIMIT:
            dxy *= NUDGE_LIMIT / n
        return p + np.array([dxy[0], dxy[1], 0.0])

    shape = Preshape(env, h, object_extent(env, tgt.geom_names, h.closing_dir(mat)) if fit is not None else None)
    opened = shape if shape.active else -1.0
    if shape.active:
        run.info["preshape_gap"] = round(shape.gap, 4)
    # over the object, line up as tightly as the room between the open fingers and the object needs
    slack = 0.5 * (shape.gap - fit.width) if fit is not None else via_tol
    line_up = float(np.clip(0.5 * slack, pos_tol, via_tol))
    reason, err = _approach(run, h, grasp, mat, approach_height, clear_height, via_tol, ori_tol, follow, line_up, opened)
    if reason != OK:
        return run.result(reason, err)
    grasp = follow(grasp)
    reason, err = run.servo(grasp, mat, opened, pos_tol, ori_tol, "descend", settle_speed=SETTLE_SPEED)
    if reason != OK:
        return run.result(reason, err)
    budget = h.spec.close_steps + 10 if close_steps is None else close_steps
    reason = run.close(grasp, mat, budget, lambda: tgt.grasped(h))
    if reason == UNSTABLE:
        return run.result(reason)
    if reason != OK:
        return run.result(GRASP_FAILED if tgt.geoms is not None else reason, float(np.linalg.norm(grasp - h.eef_pos)))

    watch = HoldWatch(tgt, h)

    def still_held() -> Optional[str]:
        return GRASP_SLIPPED if watch.lost() else None

    lift = grasp + np.array([0.0, 0.0, lift_height])
    reason, err = run.servo(lift, mat, 1.0, via_tol, 2 * ori_tol, "lift", check=still_held, ignore=tuple(tgt.geom_names))
    return run.result(reason, err)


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
