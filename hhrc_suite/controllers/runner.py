"""Stepping machinery shared by the primitives: the handled object, a budgeted PD servo, closing."""

from __future__ import annotations

from typing import Callable, Optional

import mujoco
import numpy as np
from robosuite.models.base import MujocoModel

from hhrc_suite.controllers.arm import ArmHandle
from hhrc_suite.controllers.geometry import rot_error
from hhrc_suite.controllers.results import BLOCKED, GRASP_FAILED, OK, TIMEOUT, UNSTABLE, OnStep, PrimitiveResult
from hhrc_suite.robosuite_internals import mj_data, mj_model

GRASP_STREAK = 2  # consecutive steps of both finger pads in contact that make a grasp
SERVO_GAIN = 3.0  # delta = gain * error - damping * (last step's motion), then clipped; gain > 1
SERVO_DAMPING = 2.0  # makes up for the OSC's tracking lag, damping stops the overshoot it causes
ROT_GAIN = 3.0
ROT_DAMPING = 1.0
SETTLE_SPEED = 0.004  # m a step: arrive slowly before closing / releasing
STALL_WINDOW = 8  # control steps without progress (with a contact or a joint limit) that make "blocked"
STALL_PROGRESS = 0.002  # m: less than this gained on the target over the window is no progress
LOST_STEPS = 3  # grasp-check misses in a row that count as a lost object
LOST_SHIFT = 0.015  # m: an object this far from where it sat in the gripper is lost
SQUEEZE_STEPS = 6  # a grasp that holds this long counts even if the fingers still creep, once squeezed:
SQUEEZED = 0.95  # ... a force-limited finger pushes with this share of its limit (weak fingers that creep
SQUEEZE_MAX = 16  # on an object hold it only that hard: the Jaco's), or the grasp held this long
FINGERS_STOPPED = 2e-3  # rad (or m): gripper joints moving less than this in a step have stopped
SWING_MIN = 1e-3  # m a step: the grip site going away from the target faster than this, torques clipped, swings
CREEP = 0.02  # rad (or m): fingers that closed on this much further while holding an object creep


def _geom_names(geoms):
    if isinstance(geoms, str):
        return [geoms]
    return geoms.contact_geoms if isinstance(geoms, MujocoModel) else geoms


def check_contact(sim, geoms_1, geoms_2=None) -> bool:
    """robosuite's ``sim_utils.check_contact`` (any contact between a geom of ``geoms_1`` and one of ``geoms_2``, or
    any geom with ``geoms_2`` None; each a geom name, a list of them or a ``MujocoModel``: its ``contact_geoms``), over
    the contact list's geom ids in NumPy rather than three name lookups per contact in a Python loop (same answer)."""
    m, d = mj_model(sim), mj_data(sim)
    n = d.ncon
    if n == 0:
        return False
    ids = [[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in _geom_names(gs)] if gs is not None else None
           for gs in (geoms_1, geoms_2)]
    in_1 = np.zeros(m.ngeom, bool)
    in_1[[g for g in ids[0] if g >= 0]] = True
    g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
    if ids[1] is None:
        return bool(np.any(in_1[g1] | in_1[g2]))
    in_2 = np.zeros(m.ngeom, bool)
    in_2[[g for g in ids[1] if g >= 0]] = True
    return bool(np.any((in_1[g1] & in_2[g2]) | (in_2[g1] & in_1[g2])))


def grasping(sim, gripper, object_geoms) -> bool:
    """Whether ``gripper`` (a robosuite ``GripperModel``; a robot's ``{arm: GripperModel}`` dict: any of them)
    grasps an object: at least one geom of each of its finger-pad groups (``important_geoms["left_fingerpad"]``
    and ``["right_fingerpad"]``) is in contact with one of ``object_geoms`` (a geom name, a list of them, or a
    ``MujocoModel``: its ``contact_geoms``). The rule of robosuite's ``ManipulationEnv._check_grasp``, on
    :func:`check_contact` (robosuite's ``sim_utils.check_contact``, vectorised): it needs only the env's ``sim``,
    no method of an env the primitives do not own."""
    if isinstance(gripper, dict):
        return any(grasping(sim, g, object_geoms) for g in gripper.values())
    pads = (gripper.important_geoms["left_fingerpad"], gripper.important_geoms["right_fingerpad"])
    return all(check_contact(sim, pad, object_geoms) for pad in pads)


class Target:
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
    def geom_names(self) -> list[str]:
        if self.geoms is None:
            return []
        if hasattr(self.geoms, "contact_geoms"):
            return list(self.geoms.contact_geoms)
        return [self.geoms] if isinstance(self.geoms, str) else list(self.geoms)

    @property
    def pos(self) -> np.ndarray:
        return np.array(self.env.sim.data.body_xpos[self.body_id])

    @property
    def xmat(self) -> np.ndarray:
        return np.array(self.env.sim.data.body_xmat[self.body_id]).reshape(3, 3)

    def rests_on_something(self, arm: ArmHandle) -> bool:
        """Whether the object touches anything but the robot (a surface it is being put on)."""
        m, d = self.env.sim.model, self.env.sim.data
        mine = {m.geom_name2id(n) for n in self.geom_names}
        robot = arm.robot_bodies()
        for c in d.contact[: d.ncon]:
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if a in mine and b not in mine and int(m.geom_bodyid[b]) not in robot:
                    return True
        return False

    def touches(self, arm: ArmHandle) -> bool:
        """Whether the object touches the robot (its arm or gripper) anywhere."""
        m, d = self.env.sim.model, self.env.sim.data
        mine, robot = {m.geom_name2id(n) for n in self.geom_names}, arm.robot_bodies()
        for c in d.contact[: d.ncon]:
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if a in mine and int(m.geom_bodyid[b]) in robot:
                    return True
        return False

    def grasped(self, arm: ArmHandle) -> Optional[bool]:
        """Whether both of ``arm``'s finger pads touch the object (:func:`grasping`); None if its geoms are unknown."""
        if self.geoms is None:
            return None
        return grasping(self.env.sim, arm.gripper, self.geoms)


class HoldWatch:
    """Whether a carried object is lost: the grasp check fails LOST_STEPS steps in a row, or, without
    the grasp, the object moved LOST_SHIFT from where it sat between the pads when the grasp last held
    (one step without both pads in contact, the Jaco's thumb bouncing, is no loss; nor is an object
    that slid slowly in the fingers while they held it)."""

    def __init__(self, tgt: "Target", arm: ArmHandle):
        self.tgt, self.arm, self.misses = tgt, arm, 0
        self.rel = self._rel() if tgt.known else None

    def _rel(self) -> np.ndarray:
        return self.arm.eef_mat.T @ (self.tgt.pos - self.arm.eef_pos)

    def lost(self) -> bool:
        g = self.tgt.grasped(self.arm)
        self.misses = self.misses + 1 if g is False else 0
        if self.rel is not None and g is False:
            if np.linalg.norm(self._rel() - self.rel) > LOST_SHIFT:
                return True
        elif self.rel is not None and g:
            self.rel = self._rel()
        return self.misses >= LOST_STEPS


class GripHold:
    """The gripper command while an object is carried to its target: close (+1) or, once the fingers
    have crept CREEP further while the grasp holds, 0 (the gripper's own ramp keeps its command where
    it is). Slow force-limited fingers kept closing on a held cube squeeze it out of the grip (the
    Jaco's three curled fingers: 3 cm in a hand-over). A rigid two-finger grip never creeps: always +1.
    Not used in ``pick``'s short lift: holding there let the Jaco's 4 cm Stack cube drop later."""

    def __init__(self, tgt: "Target", arm: ArmHandle):
        self.tgt, self.arm, self.q0 = tgt, arm, arm.gripper_qpos()
        m = arm.sim.model  # (robosuite's model wrapper reads the raw model's arrays)
        act = arm.gripper_actuator_ids()
        # format_action ramps (0 keeps the command) and the actuators are force limited
        self.can_hold = hasattr(arm.gripper, "current_action") and bool(np.all(m.actuator_forcelimited[act]))

    def __call__(self) -> float:
        if not self.can_hold or self.tgt.grasped(self.arm) is False:
            return 1.0
        if self.arm.grip_saturated(SQUEEZED):  # closing on would only grow the lead a release unwinds
            return 0.0
        return 0.0 if np.max(np.abs(self.arm.gripper_qpos() - self.q0)) > CREEP else 1.0


class Runner:
    """Steps the env with a shared budget, callback and step count."""

    def __init__(self, env, arm: ArmHandle, max_steps: int, on_step: OnStep):
        if max_steps < 1:
            raise ValueError(f"a primitive needs a step budget >= 1, got {max_steps}")
        self.env, self.arm, self.max_steps, self.on_step = env, arm, int(max_steps), on_step
        self.steps = 0
        self.obs = None
        self.phase_steps: dict[str, int] = {}
        self.info: dict = {}
        self.held: Optional[Target] = None  # a carried object whose contacts can block the motion too
        # the same task-space response on every arm while a primitive runs (restored by result())
        self.was_coupled = arm.couple_pos_ori(True)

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

    def blocked(self, errors: list[float], pos_tol: float, ignore=()) -> bool:
        """No progress over the last STALL_WINDOW steps, away from the target, while a contact or a
        joint limit holds the arm (its commanded torque is cancelled)."""
        if len(errors) <= STALL_WINDOW or errors[-1] <= pos_tol:
            return False
        if errors[-1 - STALL_WINDOW] - errors[-1] >= STALL_PROGRESS:
            return False
        if errors[-1] <= 2 * pos_tol:  # close to the target only a joint at its limit is a block
            if self.arm.at_joint_limit():
                self.info["contacts"], self.info["joint_limit"] = [], True
                return True
            return False
        contacts = self.arm.robot_contacts(ignore)
        if self.held is not None and self.held.known and self.held.rests_on_something(self.arm):
            contacts.append(("held object", "a surface"))  # the carried object is stuck on something
        if contacts or self.arm.at_joint_limit():
            self.info["contacts"] = sorted(set(contacts))[:6]
            self.info["joint_limit"] = self.arm.at_joint_limit()
            return True
        return False

    def free(self, ignore=()) -> bool:
        """Whether the robot touches nothing but what it carries, and what it carries rests on nothing."""
        if self.held is not None and self.held.known and self.held.rests_on_something(self.arm):
            return False
        held = tuple(self.held.geom_names) if self.held is not None else ()
        return not self.arm.robot_contacts(tuple(ignore) + held)

    @staticmethod
    def _going_away(ep: np.ndarray, prev_ep: Optional[np.ndarray], errors: list[float], per_axis: bool) -> bool:
        """Whether the grip site went away from the target over the last step, by more than SWING_MIN: in
        distance, or (``per_axis``: a descent onto a target, aimed through a funnel) along any one world
        axis. Coming down onto h1's palm the Jaco's grip site swung 12-25 mm sideways (-x) in 2-3 steps of
        clipped torques while the distance still shrank with the descent, and its block landed on the
        palm's edge 2 cm off the target (seed-9 hand-over layouts 3 and 39)."""
        if prev_ep is None or len(errors) < 2:
            return False
        if per_axis:
            return bool(np.any(np.abs(ep) > np.abs(prev_ep) + SWING_MIN))
        return errors[-1] > errors[-2] + SWING_MIN

    @staticmethod
    def stalled(errors: list[float], rot_errors: list[float], pos_tol: float) -> bool:
        """Neither position nor orientation gained anything over 2 * STALL_WINDOW steps, away from the target."""
        k = 2 * STALL_WINDOW
        if len(errors) <= k or errors[-1] <= 2 * pos_tol:
            return False
        return errors[-1 - k] - errors[-1] < STALL_PROGRESS and rot_errors[-1 - k] - rot_errors[-1] < 0.02

    def servo(self, pos, mat, grip, pos_tol: float, ori_tol: float, phase: str,
              budget: Optional[int] = None, check: Optional[Callable[[], Optional[str]]] = None,
              gain: Optional[float] = None, damping: Optional[float] = None, max_speed: Optional[float] = None,
              settle_speed: Optional[float] = None, done: Optional[Callable[[], bool]] = None,
              ignore=(), aim: Optional[Callable[[], np.ndarray]] = None,
              per_axis: Optional[bool] = None) -> tuple[str, float]:
        """Drive the grip site to (pos, mat) with a PD law on the achieved pose; returns
        (reason, final position error). ``grip``: the gripper command, or a function giving it each step.

        Delta = ``gain`` * error - ``damping`` * (motion over the last step), its translation
        capped at ``max_speed`` m a step (None: the controller's limit). Done when within
        ``pos_tol`` / ``ori_tol`` and (if ``settle_speed``) moving slower than that (m a step),
        or as soon as ``done()`` (if given) holds; ``blocked`` when it stalls against a contact
        (contacts with the geoms in ``ignore``, e.g. a carried object, do not count).
        ``aim()``: the point steered at this step (e.g. a descent funnel; default ``pos``); progress and
        arrival are measured to ``pos``. ``mat`` may be a function giving the frame each step.
        ``per_axis``: a swing is the grip site going away from the target along any one world axis (default:
        with ``aim``; :meth:`_going_away`), not only in distance.
        """
        limit = self.left if budget is None else min(budget, self.left)
        gain = SERVO_GAIN if gain is None else gain
        damping = SERVO_DAMPING if damping is None else damping
        pos = np.asarray(pos, float)
        prev_p, prev_r = self.arm.eef_pos, self.arm.eef_mat
        errors: list[float] = []
        rot_errors: list[float] = []
        prev_ep = None
        for _ in range(limit + 1):
            p, r = self.arm.eef_pos, self.arm.eef_mat
            ep, er = pos - p, rot_error(mat() if callable(mat) else mat, r)
            vp, vr = p - prev_p, rot_error(r, prev_r)
            errors.append(float(np.linalg.norm(ep)))
            rot_errors.append(float(np.linalg.norm(er)))
            away = self._going_away(ep, prev_ep, errors, per_axis=aim is not None if per_axis is None else per_axis)
            prev_ep = ep
            if done is not None and done():
                return OK, errors[-1]
            if errors[-1] <= pos_tol and np.linalg.norm(er) <= ori_tol and (
                settle_speed is None or np.linalg.norm(vp) <= settle_speed
            ):
                return OK, errors[-1]
            if self.left <= 0 or limit <= 0:
                break
            if self.blocked(errors, pos_tol, ignore):
                return BLOCKED, errors[-1]
            if self.stalled(errors, rot_errors, pos_tol):
                self.info["stalled"] = True  # no contact, no progress (out of reach, a singularity): fail fast
                return TIMEOUT, errors[-1]
            limit -= 1
            ea = ep if aim is None else aim() - p
            dpos = gain * ea - damping * vp
            if max_speed is not None and np.linalg.norm(dpos) > max_speed:
                dpos *= max_speed / np.linalg.norm(dpos)
            drot = ROT_GAIN * er - ROT_DAMPING * vr
            # the joints were asked for more torque than their actuators have (the Jaco's 6.8 Nm wrist:
            # up to 10 times) and the grip site went away from the target (``_going_away``): the clipped
            # torques no longer make the commanded motion (the Jaco's long-fingered grip site swung 9 cm
            # in x, no contact, on lowering after a fast approach, a growing swing in 1 layout in 100).
            # Ask only as much as the joints have, by the same share for the whole delta, until it comes
            # back; in free space only (against a contact the torques push: the Jaco's hand-over lowering
            # onto a palm).
            sat = self.arm.torque_saturation()
            if sat > 1.0 and away and self.free(ignore):
                dpos, drot = dpos / sat, drot / sat
            prev_p, prev_r = p, r
            if not self.step(self.arm.action(dpos, drot, grip() if callable(grip) else grip), phase):
                return UNSTABLE, float("nan")
            if check is not None:
                bad = check()
                if bad is not None:
                    return bad, float(np.linalg.norm(pos - self.arm.eef_pos))
        return TIMEOUT, float(np.linalg.norm(pos - self.arm.eef_pos))

    def hold(self, pos, mat, grip, steps: int, phase: str, until: Optional[Callable[[], bool]] = None) -> str:
        """Hold a pose while the gripper acts, for ``steps`` steps or until ``until()``."""
        for _ in range(min(steps, self.left)):
            ep = np.asarray(pos) - self.arm.eef_pos
            er = rot_error(mat, self.arm.eef_mat)
            if not self.step(self.arm.action(ep, er, grip() if callable(grip) else grip), phase):
                return UNSTABLE
            if until is not None and until():
                return OK
        return OK if until is None else TIMEOUT

    def close(self, pos, mat, budget: int, grasped: Callable[[], Optional[bool]]) -> str:
        """Close the gripper holding the pose until the grasp holds for GRASP_STREAK steps (ok) or the
        fingers stop without it (grasp_failed), within ``budget`` steps (timeout: still closing)."""
        streak, still, q = 0, 0, self.arm.gripper_qpos()
        for _ in range(min(budget, self.left)):
            ep = np.asarray(pos) - self.arm.eef_pos
            if not self.step(self.arm.action(ep, rot_error(mat, self.arm.eef_mat), 1.0), "close"):
                return UNSTABLE
            g = grasped()
            streak = streak + 1 if g else 0
            q_new = self.arm.gripper_qpos()
            still = still + 1 if np.max(np.abs(q_new - q)) < FINGERS_STOPPED else 0
            q = q_new
            # held, and squeezed: the fingers stopped on the object, or (slow, weak fingers that creep
            # along it) one pushes as hard as it can: lifted sooner, the Jaco's cube slid out in the rise
            squeezed = streak >= SQUEEZE_MAX or (streak >= SQUEEZE_STEPS and self.arm.grip_saturated(SQUEEZED))
            if (streak >= GRASP_STREAK and (still >= 1 or squeezed)) or (g is None and still >= 2):
                return OK
            if still >= 3 and not g:
                return GRASP_FAILED
        return TIMEOUT

    def result(self, reason: str, err: float = float("nan"), **info) -> PrimitiveResult:
        self.arm.couple_pos_ori(self.was_coupled)
        info = {**self.info, **info, "phase_steps": dict(self.phase_steps)}
        return PrimitiveResult(reason == OK, self.steps, reason, err, self.obs, info)
