"""``place`` and ``hand_over``: carry the grasped object over a target and release it there."""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from hhrc_suite.controllers.arm import ArmHandle
from hhrc_suite.controllers.geometry import fold_yaw, rot_error
from hhrc_suite.controllers.reachability import TILTS, ReachCheck, axis_angle_mat
from hhrc_suite.controllers.results import (
    BLOCK_DROPPED, BLOCKED, GRASP_SLIPPED, NOT_UPRIGHT, OK, TIMEOUT, OnStep, PrimitiveResult,
)
from hhrc_suite.controllers.runner import GripHold, HoldWatch, Runner, Target

FREE_RISE = 0.02  # m: the gripper rises this much after opening, off the released object
LANDED = 0.02  # m: a carried object this close above its target height, touching a surface, has landed
FUNNEL = 2.0  # m of height per m of xy error: the object comes down onto the target only as it lines up over it
LANDED_XY = 0.008  # m: ... and this close to the target in xy (not landed on the receiver's wrist beside it)
STOPPED = 0.001  # m a step: the arm has stopped
LANDED_REASON = "landed"  # internal: the lowering check saw the object leave the grip onto the target
LANDED_NEAR = 0.04  # m: ... within this of the target in xy, at most LANDED_HIGH above its height
LANDED_HIGH = 0.04
RELEASE_GAP = 0.01  # m: a gripper opens in place at least as long as its fingers take to open this far
DRAGGED = np.deg2rad(3.0)  # an object tilting this much further while the gripper opens is dragged by it
HELD_TILT = np.deg2rad(6.0)  # an object tilted more than this in the grip (a pitched grasp) is carried level
PITCHED_RELEASE = 0.0  # m: a pitched grasp lowers its object onto the surface before opening (at most this above)
UNPIN_STEP = 0.002  # m a step: ... then rises this much a step while a fingertip touches the surface
UNPIN_MAX = 0.008  # m: ... at most this far
TILT_BY = 0.5  # share of the transfer's xy way by which a reach tilt is complete
LONG_CARRY = 0.3  # m of xy way that the default step budget covers ...
LONG_CARRY_STEP = 0.01  # m: ... and a step more per this much beyond (the carry moves 11-13 mm a step)


def _grip_offset(h: ArmHandle, tgt: Target) -> np.ndarray:
    """The carried object's center from the grip site (zero where it is not known), clipped: the pads may sit
    above or below the grip site."""
    offset = (tgt.pos - h.eef_pos) if tgt.known else np.zeros(3)
    offset[2] = np.clip(offset[2], -0.06, 0.06)
    offset[:2] = np.clip(offset[:2], -0.02, 0.02)
    return offset


def _carry_and_release(
    env, target_pos, obj, geoms, body, yaw, clearance: float, release_height: float, pos_tol: float,
    ori_tol: float, via_tol: float, open_steps: int, upright_tol: Optional[float], drop_tol: float,
    max_steps: Optional[int], on_step: OnStep, robot_index: int, arm: Optional[str],
    settle: Optional[Callable[[], bool]] = None, settle_steps: int = 0, tag: str = "place",
) -> PrimitiveResult:
    h = ArmHandle(env, robot_index, arm)
    tgt = Target(env, obj, geoms, body)
    target_pos = np.asarray(target_pos, float)
    run = Runner(env, h, _default_budget(h, target_pos) if max_steps is None else max_steps, on_step)
    if yaw is not None:
        yaw = fold_yaw(yaw, h.yaw())
    upright, pitched = _object_level(h, tgt)
    if pitched:  # fingers opening off vertical drag a free object up on one side: open on the surface
        release_height = min(release_height, PITCHED_RELEASE)
    mat = level_mat = upright(h.top_down(yaw))
    # where the grip site must go so that the object's center lands on target_pos
    offset = _grip_offset(h, tgt)
    goal = target_pos - offset + np.array([0.0, 0.0, release_height])
    pitched, release_height, mat, goal = _within_reach(run, h, pitched, mat, goal, clearance, target_pos, offset,
                                                       release_height)
    z_safe = goal[2] + clearance

    watch = HoldWatch(tgt, h)
    held = tuple(tgt.geom_names)
    run.held = tgt
    grip = GripHold(tgt, h)

    def carried() -> Optional[str]:
        if watch.lost():
            if tgt.known and tgt.pos[2] < h.eef_pos[2] + offset[2] - 0.03:
                return BLOCK_DROPPED
            return GRASP_SLIPPED
        return None

    def carried_down() -> Optional[str]:
        # out of the grip onto a surface at the target: it has landed (the outcome check judges it)
        bad = carried()
        return LANDED_REASON if bad == GRASP_SLIPPED and _on_target(h, tgt, target_pos, falling=True) else bad

    # 1) rise to the safe height where we are (only if clearly below it)
    if h.eef_pos[2] < z_safe - via_tol:
        up = np.array([h.eef_pos[0], h.eef_pos[1], z_safe])
        # blend: start moving toward the goal while rising
        up[:2] += 0.3 * (goal[:2] - up[:2])
        # keep the grasp orientation while rising: turning the wrist near the robot's base, with
        # the elbow folded, couples into the position (the Panda's elbow then hits its limit)
        # done only once high enough: the carried object must clear the receiver's fingers
        reason, err = run.servo(
            up, upright(h.top_down(None)), grip, 0.01, 3 * ori_tol, "rise", check=carried,
            done=lambda: h.eef_pos[2] >= z_safe - 0.015, ignore=held,
        )
        if reason != OK:
            return run.result(reason, err)
    # 2) over the goal at the safe height
    over = np.array([goal[0], goal[1], z_safe])
    frame = _tilt_on_the_way(h, level_mat, mat, over) if "reach_tilt" in run.info else mat
    reason, err = run.servo(over, frame, grip, via_tol, 2 * ori_tol, "transfer", check=carried, ignore=held)
    if reason != OK:
        return run.result(reason, err)
    # 3) down to the release height
    # done early once the object rests at its target height (on a surface a little higher than planned)
    aim = _funnel(h, tgt, target_pos, goal, pos_tol, clearance, offset)
    done = _lowered(h, tgt, target_pos, release_height, pos_tol, stopped_on_touch=pitched, held=held)
    reason, err = run.servo(goal, mat, grip, pos_tol, ori_tol, "lower", check=carried_down, ignore=held, done=done,
                            aim=aim)
    reason = OK if reason == LANDED_REASON else reason
    reason = _release_where_stopped(run, h, tgt, target_pos, reason)
    if reason != OK:
        return run.result(reason, err)
    goal = _release_pose(run, h, goal, pos_tol)
    if pitched:  # the lower fingertip pressed into the surface: off it before opening
        goal = _unpin(run, h, goal, mat, grip, held)
    # 4) open, holding still
    reason = _release(run, h, tgt, goal, mat, open_steps)
    if reason != OK:
        return run.result(reason)
    if settle is not None and settle_steps > 0 and not settle():
        run.hold(goal + np.array([0, 0, FREE_RISE]), mat, -1.0, settle_steps, "settle", until=settle)
    return _outcome(run, h, tgt, target_pos, goal, upright_tol, drop_tol, settle)


def _release_where_stopped(run: Runner, h: ArmHandle, tgt: Target, target_pos, reason: str) -> str:
    """OK (release here) where the lowering stopped short at the target, else ``reason``: blocked, the
    object resting on a surface at the target (the Jaco's cube on the edge of h1's palm); or, with steps
    left, blocked or stalled with the object over the target, at most LANDED_HIGH above it, where it
    comes down (``info["released_over"]``, m): the Jaco's index tip on h1's wrist with its cube 5 mm over
    the palm (validation seed 13, layout 139), its cube tilting in the weak grip, stalled 5 mm over the
    palm and 8 mm off (seed 15, layout 160)."""
    if reason == BLOCKED and _on_target(h, tgt, target_pos):
        return OK
    stuck = reason == BLOCKED or (reason == TIMEOUT and run.info.get("stalled"))
    if stuck and run.left > 0 and tgt.known and _on_target(h, tgt, target_pos, falling=True):
        run.info.pop("stalled", None)
        run.info["released_over"] = round(float(tgt.pos[2] - target_pos[2]), 4)
        return OK
    return reason


def _release_pose(run: Runner, h: ArmHandle, goal, pos_tol: float) -> np.ndarray:
    """Where the gripper holds while it opens: ``goal``, or where the lowering stopped if that is more than
    ``pos_tol`` from it (``info["opened_off_goal"]``, m). The lowering stops early once the object is at
    its target (landed, or at its release point): the object has moved in the grip since the carry began,
    and ``goal`` was set from the grip offset at the start. Holding at ``goal``, the gripper went there
    with the fingers still closed on the object. The Jaco's cube, turned and pushed up in its weak grip,
    landed on h1's palm with the grip site 17 mm below its goal and 16 mm beside it: going there, the
    fingers dragged it 19 mm along the palm onto h1's wrist, where it lay 12 deg tilted (HHRCHandover
    seed 12, layout 3, ``not_upright``). Turned 18 deg, a cube landed with the grip site 15 mm above its
    goal: the gripper pressed down into it while opening and the thumb tipped it (layout 180)."""
    goal, here = np.asarray(goal, float), h.eef_pos
    off = float(np.linalg.norm(here - goal))
    if off <= pos_tol:
        return goal
    run.info["opened_off_goal"] = round(off, 4)
    return here


def _default_budget(h: ArmHandle, target_pos) -> int:
    """60 steps and the gripper's measured closing time (opening takes about as long), and a step per
    LONG_CARRY_STEP of xy way beyond LONG_CARRY (PickPlaceCan's bin to bin: 65 cm)."""
    long_way = float(np.linalg.norm(np.asarray(target_pos)[:2] - h.eef_pos[:2])) - LONG_CARRY
    return 60 + h.spec.close_steps + int(np.ceil(max(0.0, long_way) / LONG_CARRY_STEP))


def _object_level(h: ArmHandle, tgt: Target) -> tuple[Callable[[np.ndarray], np.ndarray], bool]:
    """(grip frame -> the grip frame that holds the object upright, whether the grasp is pitched): the
    identity unless the gripper is pitched off vertical and the object's up axis differs from its
    approach axis, both by more than HELD_TILT (a grasp pitched to stay inside the joint ranges: a
    top-down frame would tilt the object by the pitch; an object grasped top-down while lying tilted
    is carried as it is)."""
    if not tgt.known:
        return (lambda m: m), False
    r = tgt.xmat
    k = int(np.argmax(np.abs(r[2, :])))
    up, approach = np.sign(r[2, k]) * r[:, k], h.eef_mat[:, h.approach_axis()]
    if max(float(-up @ approach), float(-approach[2])) >= np.cos(HELD_TILT):
        return (lambda m: m), False
    up_in_grip = h.eef_mat.T @ up

    def fix(m: np.ndarray) -> np.ndarray:
        # the smallest turn of m that brings the object's up axis to world up
        return _turn_onto(m @ up_in_grip, np.array([0.0, 0.0, 1.0])) @ m

    return fix, True


def _within_reach(run: Runner, h: ArmHandle, pitched: bool, mat, goal, clearance: float, target_pos, offset,
                  release_height: float):
    """(pitched, release height, grip frame, goal): as given if the grasp is pitched (carried level) or ``mat``
    reaches ``goal`` (:func:`_reach_tilt`); else the object held top-down is tilted for reach (the fingers
    lean out, the object with them) and lowered onto the surface like a pitched grasp (``info["reach_tilt"]``,
    degrees). Not for pitched grasps: the IK misses some of their level-carry frames that the servo reaches
    (IIWA Build-v0 seed 7, step 0)."""
    release = min(release_height, PITCHED_RELEASE)
    tilt, m, g = (0.0, mat, goal) if pitched else _reach_tilt(h, mat, goal, clearance, target_pos, offset, release)
    if tilt == 0.0:
        return pitched, release_height, mat, goal
    run.info["reach_tilt"] = round(float(np.rad2deg(tilt)), 1)
    return True, release, m, g


def _reach_tilt(h: ArmHandle, mat, goal, clearance: float, target_pos, offset, pitched_release: float):
    """(0, mat, goal) if the grip frame ``mat`` can hold at ``goal`` and ``clearance`` above it inside the
    joint ranges (:class:`ReachCheck`); else the smallest tilt (TILTS, either sense) about the horizontal
    axis across the robot-base-to-target line that can, that frame (the fingers lean out, toward the
    target, and the wrist comes back in) and its goal ``pitched_release`` over the target, or (0, mat, goal)
    if none can. PickPlaceCan's target, the center of
    the can's quadrant of bin2, is 0.86 m from the base: top-down, the Panda, the IIWA and the Kinova3
    cannot reach it, and sagged in the transfer until the fingers met bin2's wall (blocked)."""
    check = ReachCheck(h)
    up = np.array([0.0, 0.0, clearance])
    if check.path([(goal + up, mat), (goal, mat)]):
        return 0.0, mat, goal
    base = h.sim.data.body_xpos[h.sim.model.body_name2id(h.robot.robot_model.root_body)]
    out = np.array([target_pos[0] - base[0], target_pos[1] - base[1], 0.0])
    if np.linalg.norm(out) < 1e-6:
        return 0.0, mat, goal
    axis = np.cross(out / np.linalg.norm(out), np.array([0.0, 0.0, 1.0]))
    local = h.eef_mat.T @ np.asarray(offset, float)
    for tilt in TILTS:
        for sign in (1.0, -1.0):
            m = axis_angle_mat(axis, sign * tilt) @ np.asarray(mat, float)
            g = np.asarray(target_pos, float) - m @ local + np.array([0.0, 0.0, pitched_release])
            if check.path([(g + up, m), (g, m)]):
                return float(sign * tilt), m, g
    return 0.0, mat, goal


def _tilt_on_the_way(h: ArmHandle, start, end, over):
    """The transfer's grip frame (a function, evaluated every step): ``start`` (the carry's level frame)
    turned toward ``end`` (its reach tilt, :func:`_reach_tilt`) in proportion to the share of the xy way
    to ``over`` made so far, complete at TILT_BY of it. Turned fully at the start of the transfer, the
    Kinova3's 30 deg tilt with PickPlaceCan's can asked its joints for 5-13 times their torque limits and
    the clipped torques swung the grip site 10-20 cm about for 33 steps before it set off (the transfer
    ran out of steps; on another layout it stalled). Complete only on arrival (TILT_BY 1), the Panda's
    posture drifted onto its shoulder and elbow limits and its retreat was blocked there."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    v = rot_error(end, start)
    angle = float(np.linalg.norm(v))
    p0 = np.array(h.eef_pos[:2])
    total = max(float(np.linalg.norm(over[:2] - p0)), 1e-6)

    def frame() -> np.ndarray:
        made = 1.0 - float(np.linalg.norm(over[:2] - h.eef_pos[:2])) / total
        share = float(np.clip(made / TILT_BY, 0.0, 1.0))
        return axis_angle_mat(v, angle * share) @ start if angle > 1e-9 else end

    return frame


def _turn_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit vector ``a`` onto ``b``."""
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    axis, c = np.cross(a, b), float(np.dot(a, b))
    s = float(np.linalg.norm(axis))
    if s < 1e-9:
        return np.eye(3)
    return axis_angle_mat(axis, float(np.arctan2(s, c)))


def _on_target(h: ArmHandle, tgt: Target, target_pos, falling: bool = False) -> bool:
    """The object (out of the grip) rests on a surface at the target, or (``falling``) is over it and
    at most LANDED_HIGH above it: it comes down there (the Jaco's cube slipping out onto h1's palm)."""
    p = tgt.pos
    near = np.linalg.norm(p[:2] - np.asarray(target_pos)[:2]) <= LANDED_NEAR
    return bool(p[2] <= target_pos[2] + LANDED_HIGH and near and (falling or tgt.rests_on_something(h)))


def _lowered(h: ArmHandle, tgt: Target, target_pos, release_height: float, pos_tol: float,
             stopped_on_touch: bool = False, held=()):
    """Lowering is done early once the object rests at its target height (on a surface a little higher
    than planned), or once the object itself is at its release point and the arm has stopped there (the
    object shifted in the grip since the start, so the grip-site goal is a few mm off where it must be).
    ``stopped_on_touch`` (a pitched grasp, lowered onto the surface): also once the arm has stopped on
    something it touches (not the object) with the object over the target, at most LANDED above it (the
    IIWA's lower fingertip met h1's palm with the block 6-7 mm above it, and pressed there until timeout)."""
    if not tgt.known:
        return None
    release = np.asarray(target_pos, float) + np.array([0.0, 0.0, release_height])
    last = [h.eef_pos]

    def done() -> bool:
        p, here = tgt.pos, h.eef_pos
        moved, last[0] = float(np.linalg.norm(here - last[0])), here
        if np.linalg.norm(p - release) <= pos_tol and moved < STOPPED:
            return True
        if (stopped_on_touch and moved < STOPPED and p[2] <= target_pos[2] + LANDED
                and np.linalg.norm(p[:2] - target_pos[:2]) <= LANDED_XY and h.robot_contacts(ignore=held)):
            return True
        return bool(p[2] <= target_pos[2] + LANDED and np.linalg.norm(p[:2] - target_pos[:2]) <= LANDED_XY
                    and tgt.rests_on_something(h))

    return done


def _funnel(h: ArmHandle, tgt: Target, target_pos, goal, pos_tol: float, clearance: float, offset):
    """The lowering servo's aim: the grip-site point that puts the object, as it sits in the gripper now,
    over the target, raised FUNNEL x its xy error (beyond ``pos_tol``): an object that overshoots
    comes down beside the target only once back over it (the IIWA's overshoot of 1-2 cm put the
    block onto h1's wrist). An object pushed up in the grip more than ``pos_tol`` since the start (the
    Jaco's cube, 9 mm by the palm's edge; it then hung 15 mm over the target until timeout) is aimed
    down by as much."""

    def aim() -> np.ndarray:
        g = np.array(goal, float)
        if tgt.known:
            g[:2] = target_pos[:2] - np.clip(tgt.pos[:2] - h.eef_pos[:2], -0.02, 0.02)
            slid = float(tgt.pos[2] - h.eef_pos[2] - offset[2])
            if slid > pos_tol:
                g[2] -= min(slid, 0.02)
        off = float(np.linalg.norm(g[:2] - h.eef_pos[:2]))
        g[2] += min(FUNNEL * max(0.0, off - pos_tol), clearance)
        return g

    return aim


def _release(run: Runner, h: ArmHandle, tgt: Target, goal, mat, open_steps: int) -> str:
    """Open for ``open_steps``, or for as long as the fingers take to open RELEASE_GAP at their measured
    closing speed if that is longer (the Jaco's: 13 steps); a slow gripper whose fingers still touch the object opens
    on, up to its closing time, rising FREE_RISE off it (pads that open barely wider than the object
    slide off it) unless the rise tips the object: then it opens where it is (rising, the Jaco's
    fingers dragged one side of its Stack cube up). Open means neither pinching nor touching: a
    finger bouncing off for a step read as an open grip and left the Jaco's hand on the block."""
    s = h.spec  # open in place at least as long as the fingers take to open RELEASE_GAP (measured speed)
    slow = int(np.ceil(RELEASE_GAP * s.close_steps / max(s.open_width - s.closed_width, 1e-3)))
    reason = run.hold(goal, mat, -1.0, max(open_steps, slow), "release")
    if reason != OK or not (tgt.grasped(h) or (tgt.known and tgt.touches(h))):
        return reason
    aim, tilt0 = goal + np.array([0.0, 0.0, FREE_RISE]), (_tilt(tgt) if tgt.known else None)
    for _ in range(min(h.spec.close_steps, run.left)):
        if tilt0 is not None and _tilt(tgt) > tilt0 + DRAGGED:
            aim, tilt0 = h.eef_pos, None  # the fingers drag the object up on one side: stop rising
        reason = run.hold(aim, mat, -1.0, 1, "release")
        if reason != OK or not (tgt.grasped(h) or (tgt.known and tgt.touches(h))):
            break
    return reason


def _unpin(run: Runner, h: ArmHandle, goal, mat, grip, held) -> np.ndarray:
    """A pitched grasp lowered onto a surface (the object resting on it) may have its lower fingertip
    pressed into that surface: opening with the tip pinned there, the IIWA's Robotiq140 linkage pulled
    the gripper 6 cm down round the block on h1's palm and tipped it (seed-6 layout 184). Rise in
    UNPIN_STEP steps, grasp held, while the gripper touches anything but the object, at most UNPIN_MAX;
    returns the pose to open at."""
    g = np.array(h.eef_pos, float)
    g[2] = max(g[2], float(goal[2]))
    for _ in range(min(int(round(UNPIN_MAX / UNPIN_STEP)), run.left)):
        if not h.robot_contacts(ignore=held):
            break
        g[2] += UNPIN_STEP
        if run.hold(g, mat, grip, 1, "unpin") != OK:
            break
    return g


def _tilt(tgt: Target) -> float:
    """Angle (rad) between the object's most vertical axis and world z."""
    return float(np.arccos(min(1.0, float(np.max(np.abs(tgt.xmat[2, :]))))))


def _outcome(run: Runner, h: ArmHandle, tgt: Target, target_pos, goal, upright_tol, drop_tol,
             settle) -> PrimitiveResult:
    """After the release: the object on the target (not fallen off), upright, received (if asked)."""
    if tgt.known:
        p = tgt.pos
        err = float(np.linalg.norm(p - target_pos))
        if p[2] < target_pos[2] - drop_tol or np.linalg.norm(p[:2] - target_pos[:2]) > 0.05:
            return run.result(BLOCK_DROPPED, err)
        if upright_tol is not None and float(np.max(np.abs(tgt.xmat[2, :]))) < np.cos(upright_tol):
            return run.result(NOT_UPRIGHT, err)
    else:
        err = float(np.linalg.norm(goal - h.eef_pos))
    if settle is not None and not settle():
        return run.result(TIMEOUT, err, receiver="not_settled")
    return run.result(OK, err)


def place(
    env,
    target_pos,
    obj=None,
    geoms=None,
    body: Optional[str] = None,
    yaw: Optional[float] = None,
    clearance: float = 0.05,
    release_height: float = 0.006,
    pos_tol: float = 0.006,
    ori_tol: float = 0.08,
    via_tol: float = 0.02,
    open_steps: int = 4,
    upright_tol: Optional[float] = np.deg2rad(15.0),
    max_steps: Optional[int] = None,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Carry the grasped object so that its center is at ``target_pos`` (world) and release it.

    The grip site rises to ``clearance`` above the release pose, moves over it, lowers to
    ``release_height`` above it and opens. ``max_steps`` defaults to 60 + the gripper's measured closing
    time, and a step per cm of xy way beyond 30 cm. With ``obj``/``body`` given, the grasp offset is
    compensated and the outcome is checked: block_dropped (object not at the target),
    not_upright (tilted more than ``upright_tol``), grasp_slipped (lost while carried).
    """
    return _carry_and_release(
        env, target_pos, obj, geoms, body, yaw, clearance, release_height, pos_tol, ori_tol, via_tol,
        open_steps, upright_tol, 0.02, max_steps, on_step, robot_index, arm, tag="place",
    )


def hand_over(
    env,
    target_pos,
    obj=None,
    geoms=None,
    body: Optional[str] = None,
    yaw: Optional[float] = None,
    clearance: float = 0.05,
    release_height: float = 0.006,
    pos_tol: float = 0.006,
    ori_tol: float = 0.08,
    via_tol: float = 0.04,
    open_steps: int = 4,
    upright_tol: Optional[float] = np.deg2rad(10.0),
    received: Optional[Callable[[], bool]] = None,
    settle_steps: int = 4,
    max_steps: Optional[int] = None,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Hand the grasped object over: release it with its center at ``target_pos`` on a receiving
    surface (e.g. a palm), after lifting ``clearance`` above the release pose (clear of the
    receiver's fingers) before moving over it. ``yaw``: align the object with the receiver
    (e.g. the palm's yaw; folded around the gripper's yaw). ``received()``: optional check that
    the receiver has the object (waits up to ``settle_steps`` after opening).
    Reasons: ok, timeout, grasp_slipped, block_dropped, not_upright, unstable.
    """
    return _carry_and_release(
        env, target_pos, obj, geoms, body, yaw, clearance, release_height, pos_tol, ori_tol, via_tol,
        open_steps, upright_tol, 0.02, max_steps, on_step, robot_index, arm,
        settle=received, settle_steps=settle_steps, tag="hand_over",
    )
