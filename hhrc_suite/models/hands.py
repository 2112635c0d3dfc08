"""Simulated human hands: the MJCF hand fixture and its run-time driver.

A hand is a *dynamic* body (free joint, gravity compensation) welded to an invisible mocap
target (``<hand>_target``) that :class:`HandDriver` moves every control step. A second weld per
block (``<hand>_hold_<block>``), off at start, is switched on at the block's *current* relative
pose to hold it, and switched off to release it. (A pure mocap hand cannot carry a block by
friction: the palm slides out from under it.)
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
from robosuite.models.objects import MujocoXMLObject
from robosuite.utils.mjcf_utils import array_to_string, string_to_array

from hhrc_suite.models import hand_fingers
from hhrc_suite.models.hand_fingers import FingerGrip, add_finger_actuators
from hhrc_suite.robosuite_internals import mj_data, mj_model

ASSET_DIR = Path(__file__).resolve().parent / "assets"

PALM_TOP_Z = 0.011  # m, palm surface above the hand frame's origin
PALM_HALF_SIZE = (0.048, 0.042)  # m, palm half extents (x along the fingers, y across)
# HHRC_FLUSH_HOLD=0: a hold weld keeps the block at the tilt it had when it was taken (before 2026-12-24)
FLUSH_HOLD = os.environ.get("HHRC_FLUSH_HOLD", "1") != "0"


class HumanHandObject(MujocoXMLObject):
    """A human hand, palm up, fingers along the hand frame's +x.

    Args:
        name (str): unique name, e.g. ``"h1"``.
        side (str): ``"right"`` (thumb on -y) or ``"left"`` (mirror image).
        fingers (bool or None): fingers and thumb on hinges (``hand_fingers``); None: ``HHRC_FINGERS``.
    """

    palm_top_z = PALM_TOP_Z
    palm_half_size = PALM_HALF_SIZE

    def __init__(self, name: str, side: str = "right", fingers: bool | None = None):
        if side not in ("right", "left"):
            raise ValueError(f"hand side must be 'right' or 'left', got {side!r}")
        self.side = side
        self.has_fingers = hand_fingers.FINGERS if fingers is None else bool(fingers)
        xml = "human_hand_fingers.xml" if self.has_fingers else "human_hand.xml"
        super().__init__(
            str(ASSET_DIR / "objects" / xml),
            name=name,
            joints=[dict(type="free", damping="0.0")],
            obj_type="all",
            duplicate_collision_geoms=True,
        )
        if side == "left":
            self._mirror_y()

    def _mirror_y(self):  # (the finger hinges' axes are along y: a mirror leaves them as they are)
        for el in list(self._obj.iter("geom")) + list(self._obj.iter("site")) + list(self._obj.iter("body"))[1:]:
            if el.get("pos") is not None:
                p = string_to_array(el.get("pos"))
                p[1] = -p[1]
                el.set("pos", array_to_string(p))
            if el.get("fromto") is not None:
                f = string_to_array(el.get("fromto"))
                f[1], f[4] = -f[1], -f[4]
                el.set("fromto", array_to_string(f))
            if el.get("euler") is not None:
                e = string_to_array(el.get("euler"))
                el.set("euler", array_to_string([-e[0], e[1], -e[2]]))

    @property
    def palm_site(self) -> str:
        return self.naming_prefix + "palm_site"

    @property
    def free_joint(self) -> str:
        """The hand's free joint (the first joint robosuite lists is a finger's once the hand has them)."""
        return self.naming_prefix + "joint0"

    @property
    def mocap_name(self) -> str:
        return f"{self.name}_target"

    @property
    def track_weld_name(self) -> str:
        return f"{self.name}_track"

    def hold_weld_name(self, block_name: str) -> str:
        return f"{self.name}_hold_{block_name}"


def yaw_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a rotation by ``yaw`` about world z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


FLIP = np.array([0.0, 1.0, 0.0, 0.0])  # 180 deg about the hand's own x axis: palm up -> palm down


def palm_down_quat(yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of a hand turned palm down, fingers at ``yaw``."""
    return quat_mul(yaw_quat(yaw), FLIP)


def add_hand_to_world(model, hand: HumanHandObject, pos, quat=(1, 0, 0, 0), blocks=()) -> None:
    """Append the hand's mocap target and welds to a built task (``ManipulationTask``).

    Must be called after the task is built: ``Task.merge_objects`` merges only assets and the
    worldbody, so the mocap body goes into ``model.worldbody`` and the welds into
    ``model.equality`` directly. ``blocks``: the objects the hand may hold (one weld each, off).
    """
    target = ET.SubElement(
        model.worldbody,
        "body",
        attrib={"name": hand.mocap_name, "mocap": "true", "pos": array_to_string(pos), "quat": array_to_string(quat)},
    )
    ET.SubElement(
        target,
        "site",
        attrib={"name": f"{hand.mocap_name}_site", "size": "0.005", "rgba": "0 0 0 0", "group": "3"},
    )
    ET.SubElement(
        model.equality,
        "weld",
        attrib={
            "name": hand.track_weld_name,
            "body1": hand.mocap_name,
            "body2": hand.root_body,
            "relpose": "0 0 0 1 0 0 0",
            "solref": "0.01 1",
        },
    )
    if hand.has_fingers:
        add_finger_actuators(model, hand)
    for block in blocks:
        ET.SubElement(
            model.equality,
            "weld",
            attrib={
                "name": hand.hold_weld_name(block.name),
                "body1": hand.root_body,
                "body2": block.root_body,
                "relpose": "0 0 0 1 0 0 0",
                "active": "false",
            },
        )


def min_jerk(tau: float) -> float:
    """Minimum-jerk time scaling s(tau) on [0, 1]."""
    tau = min(max(tau, 0.0), 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """The quaternion a fraction ``s`` of the way from ``q0`` to ``q1`` (the shorter way): a hand's
    orientation during a motion (:meth:`HandDriver.step`)."""
    q0 = q0 / np.linalg.norm(q0)
    q1 = q1 / np.linalg.norm(q1)
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    th = np.arccos(d)
    return (np.sin((1 - s) * th) * q0 + np.sin(s * th) * q1) / np.sin(th)


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product of quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_conj(q) -> np.ndarray:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def flush_on_palm(relpos, relquat, half_size) -> tuple[np.ndarray, np.ndarray]:
    """A held box's pose in the hand frame (center, quaternion) turned, by the least rotation about its
    center, so that the face nearest the palm lies flat on it (its normal along the palm normal, hand z;
    the yaw stays), then moved along hand z so that its side toward the palm is as near as before.
    (A palm pressed on a block's face holds it flush; a weld at the tilt of the take set it down on an edge,
    and turned flat about its center alone the block hung up to 1 mm off the palm.)"""
    q = np.asarray(relquat, float) / np.linalg.norm(relquat)
    rel = np.empty(9)
    mujoco.mju_quat2Mat(rel, q)
    rel = rel.reshape(3, 3)
    j = int(np.argmax(np.abs(rel[2])))  # the block axis closest to the palm normal
    axis_now = rel[:, j]
    turn_axis = np.cross(axis_now, [0.0, 0.0, np.sign(axis_now[2])])
    s = np.linalg.norm(turn_axis)
    if s < 1e-12:
        return np.asarray(relpos, float), q
    turn = np.empty(4)
    mujoco.mju_axisAngle2Quat(turn, turn_axis / s, float(np.arcsin(min(s, 1.0))))
    flat = quat_mul(turn, q)  # the turn is about axes of the hand frame: applied on the left
    half = np.asarray(half_size, float)
    reach_before = float(np.abs(rel[2]) @ half)  # the box's half extent along hand z
    toward_palm = -np.sign(relpos[2])  # the palm is at the hand's origin side
    pos = np.array(relpos, float)
    pos[2] += toward_palm * (reach_before - half[j])
    return pos, flat / np.linalg.norm(flat)


def box_half_size(model, body_id: int) -> np.ndarray:
    """Half extents of the (first) box geom on body ``body_id``."""
    boxes = np.flatnonzero((model.geom_bodyid == body_id) & (model.geom_type == mujoco.mjtGeom.mjGEOM_BOX))
    if boxes.size == 0:
        raise ValueError(f"body {body_id} has no box geom: a hand holds blocks (boxes) only")
    return np.array(model.geom_size[boxes[0]])


class HandDriver:
    """Moves one hand along scripted min-jerk motions and grasps / releases blocks by weld.

    The environment calls :meth:`step` once per control step (robosuite's ``_pre_action`` with
    ``policy_step=True``). Construct it after the sim exists (``_setup_references``); a hard reset
    rebuilds the sim, so rebuild the driver then.

    Args:
        sim (MjSim): robosuite's sim.
        hand (HumanHandObject): the hand, added with :func:`add_hand_to_world`.
        blocks (list of MujocoObject): the blocks that had hold welds created for them.
    """

    def __init__(self, sim, hand: HumanHandObject, blocks=()):
        self.sim = sim
        self.hand = hand
        m = sim.model
        self.hand_body_id = m.body_name2id(hand.root_body)
        self.mocap_id = int(mj_model(sim).body_mocapid[m.body_name2id(hand.mocap_name)])
        self.palm_site_id = m.site_name2id(hand.palm_site)
        self.hand_joint = hand.free_joint
        self.grip = FingerGrip(sim, hand) if hand.has_fingers else None
        self.hand_geoms = list(hand.contact_geoms)
        self.track_eq_id = self._eq_id(hand.track_weld_name)
        self.hold_eq = {b.name: self._eq_id(hand.hold_weld_name(b.name)) for b in blocks}
        self.block_body = {b.name: m.body_name2id(b.root_body) for b in blocks}
        self.block_half_size = {name: box_half_size(mj_model(sim), body) for name, body in self.block_body.items()}
        self.holding: str | None = None
        # the last grip (``hand_grip.grip_stages``) ended with the fingers and thumb both pressing the block, not on
        # its timeout: set by those stages, read by ``hand_grip.grip_held``; False again at reset (:meth:`teleport`)
        self.grip_held = False
        self._offsets: dict = {}  # block name -> its center in the hand frame when grasped
        self._plan = None  # (p0, q0, p1, q1, n_steps)
        self._k = 0

    def _eq_id(self, name: str) -> int:
        import mujoco

        i = mujoco.mj_name2id(mj_model(self.sim), mujoco.mjtObj.mjOBJ_EQUALITY, name)
        if i < 0:
            raise KeyError(f"no equality constraint named {name!r} in the model")
        return int(i)

    # ---- pose -------------------------------------------------------------------------------
    @property
    def target_pos(self) -> np.ndarray:
        return np.array(self.sim.data.mocap_pos[self.mocap_id])

    @property
    def target_quat(self) -> np.ndarray:
        return np.array(self.sim.data.mocap_quat[self.mocap_id])

    @property
    def palm_pos(self) -> np.ndarray:
        """World position of the palm's surface center (where a held block's bottom rests)."""
        return np.array(self.sim.data.site_xpos[self.palm_site_id])

    @property
    def hand_pos(self) -> np.ndarray:
        return np.array(self.sim.data.body_xpos[self.hand_body_id])

    @property
    def hand_xmat(self) -> np.ndarray:
        return np.array(self.sim.data.body_xmat[self.hand_body_id]).reshape(3, 3)

    def teleport(self, pos, quat=(1, 0, 0, 0)) -> None:
        """Put target and hand at a pose at once (reset time); cancels any motion."""
        pos, quat = np.asarray(pos, float), np.asarray(quat, float)
        self.sim.data.mocap_pos[self.mocap_id] = pos
        self.sim.data.mocap_quat[self.mocap_id] = quat
        self.sim.data.set_joint_qpos(self.hand_joint, np.concatenate([pos, quat]))
        self.sim.data.set_joint_qvel(self.hand_joint, np.zeros(6))
        if self.grip is not None:
            self.grip.reset_open()
        self.grip_held = False
        self._plan = None

    # ---- scripted motion ------------------------------------------------------------------------
    def move_to(self, pos, quat=None, steps: int = 20) -> None:
        """Start a min-jerk motion of the target to ``pos`` (and ``quat``, w-x-y-z) in ``steps`` control steps."""
        if steps < 1:
            raise ValueError(f"a hand motion needs at least one step, got {steps}")
        q1 = self.target_quat if quat is None else np.asarray(quat, float)
        self._plan = (self.target_pos, self.target_quat, np.asarray(pos, float), q1, int(steps))
        self._k = 0

    def stop(self, offset=(0.0, 0.0, 0.0)) -> None:
        """End the motion now, the target held where the hand is (plus ``offset``, world m): a hand that
        met what it reached for stops there instead of pressing on to a target inside it."""
        self.sim.data.mocap_pos[self.mocap_id] = self.hand_pos + np.asarray(offset, float)
        self.sim.data.mocap_quat[self.mocap_id] = np.array(self.sim.data.body_xquat[self.hand_body_id])
        self._plan = None

    @property
    def done(self) -> bool:
        """True when no motion is in progress."""
        return self._plan is None

    def step(self) -> bool:
        """Advance the current motion by one control step; returns True when it has ended."""
        if self._plan is None:
            return True
        p0, q0, p1, q1, n = self._plan
        self._k += 1
        s = min_jerk(self._k / n)
        self.sim.data.mocap_pos[self.mocap_id] = p0 + s * (p1 - p0)
        self.sim.data.mocap_quat[self.mocap_id] = slerp(q0, q1, s)
        if self._k >= n:
            self._plan = None
            return True
        return False

    # ---- holding ------------------------------------------------------------------------------
    def grasp(self, block_name: str, press: float = 0.0) -> None:
        """Hold a block: switch its weld on at the block's current pose relative to the hand, or that
        pose ``press`` m deeper toward the palm (the weld then presses the block onto the palm, which
        keeps it touching where the weld's own sag under the block's weight would lift it off)."""
        if block_name not in self.hold_eq:
            raise KeyError(f"hand {self.hand.name} has no hold weld for block {block_name!r}")
        eq = self.hold_eq[block_name]
        d = self.sim.data
        b1, b2 = self.hand_body_id, self.block_body[block_name]
        p1, q1 = np.array(d.body_xpos[b1]), np.array(d.body_xquat[b1])
        p2, q2 = np.array(d.body_xpos[b2]), np.array(d.body_xquat[b2])
        r1 = np.array(d.body_xmat[b1]).reshape(3, 3)
        relpos = r1.T @ (p2 - p1)
        relquat = quat_mul(quat_conj(q1), q2)
        if FLUSH_HOLD:
            relpos, relquat = flush_on_palm(relpos, relquat, self.block_half_size[block_name])
        self._offsets[block_name] = relpos
        eq_data = mj_model(self.sim).eq_data
        eq_data[eq, 0:3] = 0.0
        eq_data[eq, 3:6] = relpos - np.array([0.0, 0.0, press])  # palm normal: hand +z
        eq_data[eq, 6:10] = relquat / np.linalg.norm(relquat)
        mj_data(self.sim).eq_active[eq] = 1
        self.holding = block_name

    def release(self, block_name: str | None = None) -> None:
        """Release a block (default: the one held); fingers that move open."""
        name = self.holding if block_name is None else block_name
        if name is None:
            return
        self.open()
        mj_data(self.sim).eq_active[self.hold_eq[name]] = 0
        if name == self.holding:
            self.holding = None

    def hold_offset(self, block_name: str) -> np.ndarray:
        """Where the held block's center sits in the hand's frame (set by :meth:`grasp`, without its press)."""
        if block_name in self._offsets:
            return np.array(self._offsets[block_name])
        return np.array(mj_model(self.sim).eq_data[self.hold_eq[block_name], 3:6])

    def is_holding(self, block_name: str | None = None) -> bool:
        if block_name is None:
            return self.holding is not None
        return bool(mj_data(self.sim).eq_active[self.hold_eq[block_name]])

    # ---- fingers (``hand_fingers``; a hand without them: no-ops, never touching) -----------------------
    @property
    def has_fingers(self) -> bool:
        return self.grip is not None

    def open(self) -> None:
        """Open the fingers and thumb (their servos' target 0)."""
        if self.grip is not None:
            self.grip.set(False)

    def close(self) -> None:
        """Close the fingers and thumb (on the block under the palm: the contact stops them, the servos'
        force limit is the squeeze)."""
        if self.grip is not None:
            self.grip.set(True)

    def close_on(self, block_name: str | None = None) -> None:
        """:meth:`close`, for a caller that names the block it closes on (``hand_grip.grip_stages``). The name is
        not used: no finger aims at a block, whatever lies under the palm stops them."""
        self.close()

    def hold_light(self) -> None:
        """Closed fingers and thumb that touch the block press it only lightly from now on
        (``hand_fingers.HOLD_TORQUE``, fingers and thumb): enough to stay around it, too little to twist it against the
        weld."""
        if self.grip is not None and self.grip.closing:
            self.grip.set(True, torque=hand_fingers.HOLD_TORQUE)

    def finger_forces(self, block_name: str) -> np.ndarray:
        """(finger side, thumb side) normal contact forces (N) on the block now (zeros without fingers)."""
        return np.zeros(2) if self.grip is None else self.grip.side_forces(self.block_body[block_name])

    def fingers_touching(self, block_name: str, force: float | None = None) -> bool:
        """Both the finger side and the thumb side press the block, each with at least ``force`` N
        (default ``hand_fingers.PINCH_FORCE``)."""
        f = hand_fingers.PINCH_FORCE if force is None else force
        return self.grip is not None and bool(np.all(self.finger_forces(block_name) >= f))

    def fingers_touch_any(self, block_name: str) -> bool:
        """A finger or the thumb touches the block at all (what an opening hand waits to be clear of)."""
        return self.grip is not None and bool(np.any(self.finger_forces(block_name) > 0.0))

    def fingers_around(self) -> bool:
        """The held block has the fingers and thumb pressing it from both sides (``weld_log``)."""
        return self.holding is not None and self.fingers_touching(self.holding)
