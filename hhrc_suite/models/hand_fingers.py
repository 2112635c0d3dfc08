"""Fingers that move (the default; ``HHRC_FINGERS=0``: the rigid mitten): the human hand's four fingers and
opposing thumb on hinges, driven by MuJoCo position actuators, and the grip queries the hand acts use.

The hand (``assets/objects/human_hand_fingers.xml``) has two child bodies with gravity compensation under its
palm body: ``fingers`` (the four fingers on one hinge at the knuckles, x +0.044) and ``thumb`` (on a hinge at
the heel of the palm, x -0.044, opposing them). Open (joint 0) the fingers lie as the rigid mitten's did and the
thumb lies back inside the wrist; closed on a block lying on the palm (or hanging under a palm facing down) the
fingers press its +x face and the thumb its -x face (hand frame), their tips ~8 mm short of its far face, so a
block set down on a tower or the table never has a finger under it.

Drive: one ``<position>`` actuator per hinge, appended to the built model's ``<actuator>`` after robosuite's (the
robot's actuator indices, ``env.action_dim`` and robosuite's ctrl writes, which go by those indices, are
unchanged). Its target is 0 (open) or the hinge's upper limit (closing): the contact stops the hinge and the
actuator's ``forcerange`` caps the squeeze (``GRIP_TORQUE`` N m: ~6 N at the fingertips, about 11 times a block's
weight in friction at mu 1 from two sides; for h2's take at the pass point, once both sides touch the block,
``HOLD_TORQUE``, ~2 N: enough to stay on it, too little to twist it against the hold weld). The hinges' range
starts at -0.05 rad, below the open pose: open, no joint-limit row comes and goes in the constraint arrays with
their jitter (it shifted the contact rows a force read between ``mj_step1`` and the solve looks up). A position
servo rather than a motor: open is a pose, held against the fingers' own dynamics, and the gain is low enough
(with the hinges' armature) to be stable at dt 4 ms.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from hhrc_suite.robosuite_internals import mj_data, mj_model

# the hands have fingers that move and grip (the default since 2026-12-24's twelfth session, docs/physics.md);
# HHRC_FINGERS=0: the rigid mitten (no finger actuators, no grip stages in the acts)
FINGERS = os.environ.get("HHRC_FINGERS", "1") != "0"
FLEX_JOINTS = ("fingers_flex", "thumb_flex")  # the hinges (unprefixed names in the hand's XML)
GRIP_BODIES = ("fingers", "thumb")  # the finger side and the thumb side of a grip
CLOSED = 2.4  # rad: a closing hinge's target (its upper limit; a block stops it at ~1.7-2.0)
GRIP_KP = 0.5  # N m / rad: the position actuators' gain
GRIP_TORQUE = 0.25  # N m: their force limit (the squeeze)
HOLD_TORQUE = (0.08, 0.05)  # N m: (fingers, thumb) force limits once both sides touch a block h2 will set on a tower
# (HandDriver.hold_light; the weld holds it): at GRIP_TORQUE the thumb, shorter than the fingers, pressed 14 N against
# their 8 palm up and twisted the welded block 3-5 deg in the hand (h2 set it down 3.3 deg tilted); at 0.03 / 0.03 the
# fingers lagged off the block in h2's turns (palm down without fingers around); at 0.08 / 0.03 the thumb, for a
# control step mid-turn (seed 4, 4 of 40 episodes); 0.08 / 0.05: ~2.6 / ~3.4 N, 0.16 deg at the set-down
PINCH_FORCE = 0.2  # N: each side of a grip presses the block at least this hard for it to count as around it


def add_finger_actuators(model, hand) -> None:
    """Append ``hand``'s finger and thumb position actuators to a built task's ``<actuator>`` (after the
    robot's) and a contact exclusion between its fingers and thumb bodies (siblings: never meant to touch)."""
    for joint in FLEX_JOINTS:
        ET.SubElement(model.actuator, "position", attrib={
            "name": f"{hand.naming_prefix}{joint}_servo", "joint": f"{hand.naming_prefix}{joint}",
            "kp": str(GRIP_KP), "ctrllimited": "true", "ctrlrange": f"0 {CLOSED}",
            "forcelimited": "true", "forcerange": f"{-GRIP_TORQUE} {GRIP_TORQUE}",
        })
    ET.SubElement(model.contact, "exclude", attrib={
        "name": f"{hand.naming_prefix}fingers_thumb", "body1": f"{hand.naming_prefix}fingers",
        "body2": f"{hand.naming_prefix}thumb"})


class FingerGrip:
    """The run-time side of one hand's fingers: open / close them, and their contact forces on a block."""

    def __init__(self, sim, hand):
        m = mj_model(sim)
        self.sim = sim
        p = hand.naming_prefix
        self.act = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{p}{j}_servo") for j in FLEX_JOINTS]
        joints = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{p}{j}") for j in FLEX_JOINTS]
        self.qadr = [int(m.jnt_qposadr[j]) for j in joints]
        self.dadr = [int(m.jnt_dofadr[j]) for j in joints]
        body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{p}{b}") for b in GRIP_BODIES]
        self.side_of_body = {int(b): k for k, b in enumerate(body)}  # body id -> 0 (fingers) / 1 (thumb)

    def set(self, closed: bool, torque=GRIP_TORQUE) -> None:
        """Open, or close with at most ``torque`` N m at each hinge (one value, or (fingers, thumb))."""
        m = mj_model(self.sim)
        for a, t in zip(self.act, np.broadcast_to(torque, (2,))):
            mj_data(self.sim).ctrl[a] = CLOSED if closed else 0.0
            m.actuator_forcerange[a] = (-t, t)

    @property
    def closing(self) -> bool:
        return bool(mj_data(self.sim).ctrl[self.act[0]] > 0.0)

    def reset_open(self) -> None:
        """The fingers open at once (reset time)."""
        d = mj_data(self.sim)
        for q, v in zip(self.qadr, self.dadr):
            d.qpos[q] = 0.0
            d.qvel[v] = 0.0
        self.set(False)

    def angles(self) -> np.ndarray:
        qpos = mj_data(self.sim).qpos
        return np.array([qpos[q] for q in self.qadr])

    def side_forces(self, block_body: int) -> np.ndarray:
        """(fingers, thumb): the normal contact force (N) each side presses on body ``block_body`` with now."""
        m, d = mj_model(self.sim), mj_data(self.sim)
        out, f6, n = np.zeros(2), np.zeros(6), d.ncon
        b1, b2 = m.geom_bodyid[d.contact.geom1[:n]], m.geom_bodyid[d.contact.geom2[:n]]
        other = np.where(b1 == block_body, b2, np.where(b2 == block_body, b1, -1))
        side = np.zeros(m.nbody + 1, bool)  # (index -1: no other body)
        side[list(self.side_of_body)] = True
        for i in np.flatnonzero(side[other]):  # (in contact order: the same sums)
            mujoco.mj_contactForce(m, d, int(i), f6)
            out[self.side_of_body[int(other[i])]] += abs(float(f6[0]))
        return out


def log_hold_step(weld_log: dict, driver, touching: bool) -> None:
    """One control step of ``driver``'s hand holding a block by weld, into the env's ``weld_log``: with no
    contact, palm down, and palm down without fingers around the block (``palm_down_unpinched``: every
    palm-down step of a hand without fingers that move)."""
    weld_log["steps"] += 1
    weld_log["no_contact"] += int(not touching)
    down = bool(driver.hand_xmat[2, 2] < 0)
    weld_log["palm_down"] += int(down)
    weld_log["palm_down_unpinched"] += int(down and not driver.fingers_around())
