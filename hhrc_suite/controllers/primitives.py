"""Closed-loop manipulation primitives over robosuite's OSC_POSE arm controller.

Each primitive computes delta actions from the error between the end effector (the gripper's
grip site) and a target, clipped to the controller's input range (default ±1 = ±5 cm and
±0.5 rad a step), steps the env, and stops when within tolerance or when its step budget is
spent. Each returns a :class:`PrimitiveResult`. Robot-agnostic: the arm, its controller, the
gripper and the grip site come from ``env.robots[robot_index]``; the arm controller must be
OSC_POSE with ``input_type="delta"`` (robosuite's default composite config for single arms).

Orientation: targets are "top-down" poses: the grip frame's approach axis (whichever of its axes
points most nearly down at the start) is aligned with world -z, and a yaw about world z is chosen.
A cube's yaw is folded (90° symmetry) around the gripper's *current* yaw, so the wrist turns at
most 45° (for the Panda's home grip frame Rz(+90°)·diag(1,-1,-1) that is folding around +90°,
not 0°, which would drive joint 7 to its limit).

Call shapes (a contract): ``reach(env, target_pos, ...)``, ``pick(env, target_pos, ...)``,
``place(env, target_pos, ...)``, ``hand_over(env, target_pos, ...)``, ``retreat(env, ...)``.
No import of hhrc_suite.tasks or hhrc_suite.environments: usable in any robosuite project.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import robosuite.utils.transform_utils as T

OK = "ok"
TIMEOUT = "timeout"
GRASP_FAILED = "grasp_failed"  # the gripper closed on nothing
GRASP_SLIPPED = "grasp_slipped"  # the object left the gripper while carried, still near it
BLOCK_DROPPED = "block_dropped"  # the object fell (while carried, or off the target after release)
NOT_UPRIGHT = "not_upright"  # released object is tilted
UNSTABLE = "unstable"  # the simulation blew up (non-finite state)
REASONS = (OK, TIMEOUT, GRASP_FAILED, GRASP_SLIPPED, BLOCK_DROPPED, NOT_UPRIGHT, UNSTABLE)

OnStep = Optional[Callable[[dict], None]]

GRASP_STREAK = 2  # consecutive steps of both finger pads in contact that make a grasp
SERVO_GAIN = 3.0  # delta = gain * error - damping * (last step's motion), then clipped; gain > 1
SERVO_DAMPING = 2.0  # makes up for the OSC's tracking lag, damping stops the overshoot it causes
ROT_GAIN = 3.0
ROT_DAMPING = 1.0
SETTLE_SPEED = 0.004  # m a step: arrive slowly before closing / releasing


@dataclass
class PrimitiveResult:
    """Outcome of one primitive.

    success: the primitive reached its goal; steps: control steps it used (env.step calls);
    reason: one of ``REASONS``; pos_error: final end-effector (or object) position error in m;
    obs: the last observation; info: extra per-primitive data (e.g. ``phase_steps``).
    """

    success: bool
    steps: int
    reason: str
    pos_error: float = float("nan")
    obs: Optional[dict] = field(default=None, repr=False)
    info: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.success


class ArmHandle:
    """The robot arm a primitive drives: controller checks, grip-site state, action assembly."""

    def __init__(self, env, robot_index: int = 0, arm: Optional[str] = None):
        self.env = env
        self.robot = env.robots[robot_index]
        self.arm = arm if arm is not None else self.robot.arms[0]
        try:
            self.controller = self.robot.part_controllers[self.arm]
        except (AttributeError, KeyError) as err:
            raise ValueError(f"robot {type(self.robot).__name__} has no arm controller for arm {self.arm!r}") from err
        name = getattr(self.controller, "name", type(self.controller).__name__)
        if name != "OSC_POSE":
            raise TypeError(
                f"primitives need an OSC_POSE arm controller, but arm {self.arm!r} of "
                f"{type(self.robot.robot_model).__name__} uses {name}; use "
                "load_composite_controller_config(robot=...) (the default for single arms)"
            )
        if self.controller.input_type != "delta":
            raise TypeError(f"primitives send delta actions; the arm controller has input_type={self.controller.input_type!r}")
        self.scale = np.abs(np.asarray(self.controller.output_max, float) - np.asarray(self.controller.output_min, float)) / np.abs(
            np.asarray(self.controller.input_max, float) - np.asarray(self.controller.input_min, float)
        )
        self.gripper = self.robot.gripper[self.arm] if isinstance(self.robot.gripper, dict) else self.robot.gripper
        self.eef_site_id = self.robot.eef_site_id[self.arm] if isinstance(self.robot.eef_site_id, dict) else self.robot.eef_site_id
        self.grip_dof = int(getattr(self.gripper, "dof", 1) or 0)
        # offset of this robot's actions in the env's action vector
        self.action_offset = sum(r.action_dim for r in env.robots[:robot_index])

    # ---- state --------------------------------------------------------------------------------
    @property
    def sim(self):
        return self.env.sim

    @property
    def eef_pos(self) -> np.ndarray:
        return np.array(self.sim.data.site_xpos[self.eef_site_id])

    @property
    def eef_mat(self) -> np.ndarray:
        return np.array(self.sim.data.site_xmat[self.eef_site_id]).reshape(3, 3)

    def approach_axis(self) -> int:
        """Index of the grip-frame axis that points most nearly down."""
        return int(np.argmin(self.eef_mat[2, :]))

    def yaw(self) -> float:
        """Yaw of the grip frame's first horizontal axis (the first axis that is not the approach axis)."""
        a = self.approach_axis()
        c = self.eef_mat[:, 0 if a != 0 else 1]
        return float(np.arctan2(c[1], c[0]))

    def top_down(self, yaw: Optional[float] = None) -> np.ndarray:
        """Target grip orientation: approach axis exactly down, reference axis at ``yaw`` (None: current)."""
        r = self.eef_mat
        a = self.approach_axis()
        down = np.array([0.0, 0.0, -1.0])
        axis = np.cross(r[:, a], down)
        s, c = np.linalg.norm(axis), float(np.dot(r[:, a], down))
        if s > 1e-9:
            level = T.quat2mat(T.axisangle2quat(axis / s * np.arctan2(s, c))) @ r
        else:
            level = r
        ref = level[:, 0 if a != 0 else 1]
        psi = float(np.arctan2(ref[1], ref[0]))
        if yaw is None:
            return level
        return _rot_z(yaw - psi) @ level

    # ---- actions ------------------------------------------------------------------------------
    def action(self, dpos: np.ndarray, drot: np.ndarray, grip: float) -> np.ndarray:
        """Env action for a world-frame position / axis-angle delta (m, rad) and a gripper command."""
        if self.controller.input_ref_frame == "base" and self.controller.origin_ori is not None:
            r = np.asarray(self.controller.origin_ori)
            dpos, drot = r.T @ dpos, r.T @ drot
        arm_action = np.clip(np.concatenate([dpos, drot]) / self.scale, -1.0, 1.0)
        parts = {self.arm: arm_action}
        if self.grip_dof > 0:
            parts[f"{self.arm}_gripper"] = np.full(self.grip_dof, float(grip))
        robot_action = self.robot.create_action_vector(parts)
        full = np.zeros(self.env.action_dim)
        full[self.action_offset : self.action_offset + len(robot_action)] = robot_action
        return full


def _rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_error(desired: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame axis-angle taking ``current`` to ``desired``."""
    q = T.mat2quat(desired @ current.T)
    if q[3] < 0:
        q = -q
    return T.quat2axisangle(q)


def fold_yaw(yaw: float, around: float, symmetry: float = np.pi / 2) -> float:
    """The angle equivalent to ``yaw`` modulo ``symmetry`` nearest to ``around``."""
    return around + (yaw - around + symmetry / 2) % symmetry - symmetry / 2


def object_yaw(xmat: np.ndarray) -> float:
    """Yaw of a body's x axis (for a cube: any face normal; fold it with :func:`fold_yaw`)."""
    r = np.asarray(xmat).reshape(3, 3)
    # use the body axis that is most horizontal, so a cube lying on any face works
    k = int(np.argmin(np.abs(r[2, :])))
    return float(np.arctan2(r[1, k], r[0, k]))


class _Target:
    """What a primitive knows of the object it handles: body id and contact geoms (optional)."""

    def __init__(self, env, obj=None, geoms=None, body=None):
        self.obj = obj
        self.geoms = geoms if geoms is not None else obj
        self.body_id = None
        name = body if body is not None else (getattr(obj, "root_body", None) if obj is not None else None)
        if name is not None:
            self.body_id = env.sim.model.body_name2id(name)
        self.env = env

    @property
    def known(self) -> bool:
        return self.body_id is not None

    @property
    def pos(self) -> np.ndarray:
        return np.array(self.env.sim.data.body_xpos[self.body_id])

    @property
    def xmat(self) -> np.ndarray:
        return np.array(self.env.sim.data.body_xmat[self.body_id]).reshape(3, 3)

    def grasped(self, arm: ArmHandle) -> Optional[bool]:
        """robosuite's ``_check_grasp`` (both finger pads touch the object); None if unknown."""
        if self.geoms is None or not hasattr(self.env, "_check_grasp"):
            return None
        return bool(self.env._check_grasp(gripper=arm.gripper, object_geoms=self.geoms))


class _Runner:
    """Steps the env with a shared budget, callback and step count."""

    def __init__(self, env, arm: ArmHandle, max_steps: int, on_step: OnStep):
        if max_steps < 1:
            raise ValueError(f"a primitive needs a step budget >= 1, got {max_steps}")
        self.env, self.arm, self.max_steps, self.on_step = env, arm, int(max_steps), on_step
        self.steps = 0
        self.obs = None
        self.phase_steps: dict[str, int] = {}

    @property
    def left(self) -> int:
        return self.max_steps - self.steps

    def step(self, action, phase: str) -> bool:
        """One env step; False if the sim became unstable."""
        self.obs, _, _, _ = self.env.step(action)
        self.steps += 1
        self.phase_steps[phase] = self.phase_steps.get(phase, 0) + 1
        if self.on_step is not None:
            self.on_step(self.obs)
        d = self.env.sim.data
        return bool(np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all())

    def servo(
        self,
        pos,
        mat,
        grip: float,
        pos_tol: float,
        ori_tol: float,
        phase: str,
        budget: Optional[int] = None,
        check: Optional[Callable[[], Optional[str]]] = None,
        gain: Optional[float] = None,
        damping: Optional[float] = None,
        max_speed: Optional[float] = None,
        settle_speed: Optional[float] = None,
        done: Optional[Callable[[], bool]] = None,
    ) -> tuple[str, float]:
        """Drive the grip site to (pos, mat) with a PD law on the achieved pose; returns
        (reason, final position error).

        Delta = ``gain`` * error - ``damping`` * (motion over the last step), its translation
        capped at ``max_speed`` m a step (None: the controller's limit). Done when within
        ``pos_tol`` / ``ori_tol`` and (if ``settle_speed``) moving slower than that (m a step),
        or as soon as ``done()`` (if given) holds.
        """
        limit = self.left if budget is None else min(budget, self.left)
        gain = SERVO_GAIN if gain is None else gain
        damping = SERVO_DAMPING if damping is None else damping
        pos = np.asarray(pos, float)
        prev_p, prev_r = self.arm.eef_pos, self.arm.eef_mat
        for _ in range(limit + 1):
            p, r = self.arm.eef_pos, self.arm.eef_mat
            ep = pos - p
            er = _rot_error(mat, r)
            vp = p - prev_p
            vr = _rot_error(r, prev_r)
            if done is not None and done():
                return OK, float(np.linalg.norm(ep))
            if np.linalg.norm(ep) <= pos_tol and np.linalg.norm(er) <= ori_tol and (
                settle_speed is None or np.linalg.norm(vp) <= settle_speed
            ):
                return OK, float(np.linalg.norm(ep))
            if self.left <= 0 or limit <= 0:
                break
            limit -= 1
            dpos = gain * ep - damping * vp
            if max_speed is not None:
                n = np.linalg.norm(dpos)
                if n > max_speed:
                    dpos *= max_speed / n
            drot = ROT_GAIN * er - ROT_DAMPING * vr
            prev_p, prev_r = p, r
            if not self.step(self.arm.action(dpos, drot, grip), phase):
                return UNSTABLE, float("nan")
            if check is not None:
                bad = check()
                if bad is not None:
                    return bad, float(np.linalg.norm(pos - self.arm.eef_pos))
        return TIMEOUT, float(np.linalg.norm(pos - self.arm.eef_pos))

    def hold(self, pos, mat, grip: float, steps: int, phase: str, until: Optional[Callable[[], bool]] = None) -> str:
        """Hold a pose while the gripper acts, for ``steps`` steps or until ``until()``."""
        for _ in range(min(steps, self.left)):
            ep = np.asarray(pos) - self.arm.eef_pos
            er = _rot_error(mat, self.arm.eef_mat)
            if not self.step(self.arm.action(ep, er, grip), phase):
                return UNSTABLE
            if until is not None and until():
                return OK
        return OK if until is None else TIMEOUT

    def result(self, reason: str, err: float = float("nan"), **info) -> PrimitiveResult:
        info["phase_steps"] = dict(self.phase_steps)
        return PrimitiveResult(reason == OK, self.steps, reason, err, self.obs, info)


# ---- primitives -------------------------------------------------------------------------------


def reach(
    env,
    target_pos,
    yaw: Optional[float] = None,
    target_mat: Optional[np.ndarray] = None,
    grip: float = -1.0,
    pos_tol: float = 0.01,
    ori_tol: float = 0.1,
    max_steps: int = 40,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Move the grip site to ``target_pos`` (world, m), top-down at ``yaw`` (None: keep the current
    yaw) or at ``target_mat``; ``grip`` is the gripper command held meanwhile (-1 open, +1 closed)."""
    h = ArmHandle(env, robot_index, arm)
    run = _Runner(env, h, max_steps, on_step)
    mat = h.top_down(yaw) if target_mat is None else np.asarray(target_mat)
    reason, err = run.servo(target_pos, mat, grip, pos_tol, ori_tol, "reach")
    return run.result(reason, err)


def pick(
    env,
    target_pos,
    obj=None,
    geoms=None,
    body: Optional[str] = None,
    yaw: Optional[float] = None,
    approach_height: float = 0.035,
    clear_height: float = 0.06,
    lift_height: float = 0.08,
    pos_tol: float = 0.006,
    ori_tol: float = 0.08,
    via_tol: float = 0.02,
    close_steps: int = 8,
    grasp_depth: float = 0.0,
    max_steps: int = 70,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Grasp an object top-down at ``target_pos`` (the grasp point, world) and lift it.

    Which object: ``obj`` (a robosuite ``MujocoObject``: grasp checked with its contact geoms,
    yaw read from its body) or ``geoms`` (names) and ``body`` (name). ``yaw``: the grasp yaw
    (default: the object's yaw folded around the gripper's current yaw; without an object, the
    current yaw). Phases: over the object at ``clear_height`` above the grasp point (the wrist turns
    there, fingers clear of the object and its neighbours), straight down to ``approach_height``,
    down to the grasp point, close (until robosuite's ``_check_grasp`` holds, at most
    ``close_steps``), lift by ``lift_height``. With an object given, the descent follows it if it
    was nudged meanwhile (xy; a grasp at its old spot would close on air).
    Reasons: ok, timeout, grasp_failed, grasp_slipped, unstable.
    """
    h = ArmHandle(env, robot_index, arm)
    tgt = _Target(env, obj, geoms, body)
    run = _Runner(env, h, max_steps, on_step)
    target_pos = np.asarray(target_pos, float)
    if yaw is None and tgt.known:
        yaw = fold_yaw(object_yaw(tgt.xmat), h.yaw())
    mat = h.top_down(yaw)
    # grasp_depth: grip site this far below the grasp point (m; per-gripper tuning, default 0)
    target_pos = target_pos - np.array([0.0, 0.0, float(grasp_depth)])
    obj_start = tgt.pos if tgt.known else None

    def follow(p: np.ndarray) -> np.ndarray:
        # shift a target by the object's xy displacement since the start (bounded: a knocked-away
        # object is not chased across the table)
        if obj_start is None:
            return p
        d = tgt.pos[:2] - obj_start[:2]
        n = float(np.linalg.norm(d))
        if n > 0.04:
            d *= 0.04 / n
        return p + np.array([d[0], d[1], 0.0])

    above = target_pos + np.array([0.0, 0.0, approach_height])
    high = target_pos + np.array([0.0, 0.0, max(approach_height, clear_height)])
    # approach: over the object, high enough that the fingers clear it and its neighbours while the
    # wrist turns and the servo overshoots (at approach_height they can knock the object away);
    # finish orientation before descending (turning the wrist while descending near the robot's
    # base drags the grip site sideways)
    if clear_height > approach_height and h.eef_pos[2] > above[2] + via_tol:
        reason, err = run.servo(high, mat, -1.0, via_tol, ori_tol, "approach")
        if reason != OK:
            return run.result(reason, err)
        reason, err = run.servo(follow(above), mat, -1.0, via_tol, ori_tol, "lower")
    else:
        reason, err = run.servo(above, mat, -1.0, via_tol, ori_tol, "approach")
    if reason != OK:
        return run.result(reason, err)
    target_pos = follow(target_pos)
    reason, err = run.servo(target_pos, mat, -1.0, pos_tol, ori_tol, "descend", settle_speed=SETTLE_SPEED)
    if reason != OK:
        return run.result(reason, err)
    # close
    streak = [0]

    def closed() -> bool:
        g = tgt.grasped(h)
        streak[0] = streak[0] + 1 if g else 0
        return streak[0] >= GRASP_STREAK

    if tgt.geoms is not None and hasattr(env, "_check_grasp"):
        reason = run.hold(target_pos, mat, 1.0, close_steps, "close", until=closed)
        if reason == UNSTABLE:
            return run.result(reason)
        if reason != OK:
            return run.result(GRASP_FAILED, float(np.linalg.norm(target_pos - h.eef_pos)))
    else:
        reason = run.hold(target_pos, mat, 1.0, close_steps, "close")
        if reason != OK:
            return run.result(reason)
    start_z = tgt.pos[2] if tgt.known else None

    def still_held() -> Optional[str]:
        if tgt.grasped(h) is False:
            return GRASP_SLIPPED
        return None

    lift = target_pos + np.array([0.0, 0.0, lift_height])
    reason, err = run.servo(lift, mat, 1.0, via_tol, 2 * ori_tol, "lift", check=still_held)
    if reason == GRASP_SLIPPED and tgt.known and tgt.pos[2] < start_z + 0.005:
        reason = GRASP_SLIPPED
    return run.result(reason, err)


def _carry_and_release(
    env,
    target_pos,
    obj,
    geoms,
    body,
    yaw,
    clearance: float,
    release_height: float,
    pos_tol: float,
    ori_tol: float,
    via_tol: float,
    open_steps: int,
    upright_tol: Optional[float],
    drop_tol: float,
    max_steps: int,
    on_step: OnStep,
    robot_index: int,
    arm: Optional[str],
    settle: Optional[Callable[[], bool]] = None,
    settle_steps: int = 0,
    tag: str = "place",
) -> PrimitiveResult:
    h = ArmHandle(env, robot_index, arm)
    tgt = _Target(env, obj, geoms, body)
    run = _Runner(env, h, max_steps, on_step)
    target_pos = np.asarray(target_pos, float)
    if yaw is not None:
        yaw = fold_yaw(yaw, h.yaw())
    mat = h.top_down(yaw)
    # where the grip site must go so that the object's center lands on target_pos
    offset = (tgt.pos - h.eef_pos) if tgt.known else np.zeros(3)
    offset[2] = min(offset[2], 0.0)
    offset[:2] = np.clip(offset[:2], -0.02, 0.02)
    goal = target_pos - offset + np.array([0.0, 0.0, release_height])
    z_safe = goal[2] + clearance

    def carried() -> Optional[str]:
        g = tgt.grasped(h)
        if g is False:
            if tgt.known and tgt.pos[2] < h.eef_pos[2] + offset[2] - 0.03:
                return BLOCK_DROPPED
            return GRASP_SLIPPED
        return None

    # 1) rise to the safe height where we are (only if clearly below it)
    if h.eef_pos[2] < z_safe - via_tol:
        up = np.array([h.eef_pos[0], h.eef_pos[1], z_safe])
        # blend: start moving toward the goal while rising
        up[:2] += 0.3 * (goal[:2] - up[:2])
        # keep the grasp orientation while rising: turning the wrist near the robot's base, with
        # the elbow folded, couples into the position (the Panda's elbow then hits its limit)
        # done only once high enough: the carried object must clear the receiver's fingers
        reason, err = run.servo(
            up, h.top_down(None), 1.0, 0.01, 3 * ori_tol, "rise", check=carried,
            done=lambda: h.eef_pos[2] >= z_safe - 0.015,
        )
        if reason != OK:
            return run.result(reason, err)
    # 2) over the goal at the safe height
    over = np.array([goal[0], goal[1], z_safe])
    reason, err = run.servo(over, mat, 1.0, via_tol, 2 * ori_tol, "transfer", check=carried)
    if reason != OK:
        return run.result(reason, err)
    # 3) down to the release height
    reason, err = run.servo(goal, mat, 1.0, pos_tol, ori_tol, "lower", check=carried)
    if reason != OK:
        return run.result(reason, err)
    # 4) open, holding still
    reason = run.hold(goal, mat, -1.0, open_steps, "release")
    if reason != OK:
        return run.result(reason)
    if settle is not None and settle_steps > 0 and not settle():
        run.hold(goal + np.array([0, 0, 0.01]), mat, -1.0, settle_steps, "settle", until=settle)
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
    max_steps: int = 60,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Carry the grasped object so that its center is at ``target_pos`` (world) and release it.

    The grip site rises to ``clearance`` above the release pose, moves over it, lowers to
    ``release_height`` above it and opens. With ``obj``/``body`` given, the grasp offset is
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
    max_steps: int = 60,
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


def retreat(
    env,
    height: float = 0.08,
    target_pos=None,
    grip: float = -1.0,
    pos_tol: float = 0.02,
    ori_tol: float = 0.2,
    max_steps: int = 20,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Move away: up by ``height`` (or to ``target_pos``), keeping the orientation, gripper open."""
    h = ArmHandle(env, robot_index, arm)
    run = _Runner(env, h, max_steps, on_step)
    goal = h.eef_pos + np.array([0.0, 0.0, height]) if target_pos is None else np.asarray(target_pos, float)
    reason, err = run.servo(goal, h.top_down(None), grip, pos_tol, ori_tol, "retreat")
    return run.result(reason, err)
