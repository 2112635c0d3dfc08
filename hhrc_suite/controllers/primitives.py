"""Closed-loop manipulation primitives over robosuite's OSC_POSE arm controller (the public face).

Each primitive computes delta actions from the error between the end effector and a target,
clipped to the controller's input range (default ±1 = ±5 cm and ±0.5 rad a step), steps the env,
and stops when within tolerance, when its step budget is spent, or as soon as it fails (a named
reason). Each returns a :class:`PrimitiveResult`. Robot-agnostic: the arm, its controller, the
gripper and the grip site come from ``env.robots[robot_index]``; what a grasp needs of the gripper
(where the pads are, how wide it opens and closes, how long closing takes) is measured from the
model (:mod:`hhrc_suite.controllers.gripper_model`). The arm controller must be OSC_POSE with
``input_type="delta"`` (robosuite's default composite config for single arms).

Orientation: targets are "top-down" poses: the grip frame's approach axis (whichever of its axes
points most nearly down at the start) is aligned with world -z, and a yaw about world z is chosen.
A cube's yaw is folded (90° symmetry) around the gripper's *current* yaw, so the wrist turns at
most 45°.

Call shapes (a contract): ``reach(env, target_pos, ...)``, ``pick(env, target_pos, ...)``,
``place(env, target_pos, ...)``, ``hand_over(env, target_pos, ...)``, ``retreat(env, ...)``.
No import of hhrc_suite.tasks or hhrc_suite.environments: usable in any robosuite project.
This module re-exports the pieces, which live in one module each.
"""

from hhrc_suite.controllers.arm import ArmHandle
from hhrc_suite.controllers.carry import hand_over, place
from hhrc_suite.controllers.geometry import fold_yaw, object_yaw, rot_error, rot_z
from hhrc_suite.controllers.grasp import GraspCheck, can_grasp, pick
from hhrc_suite.controllers.motion import reach, retreat
from hhrc_suite.controllers.results import (
    BLOCK_DROPPED, BLOCKED, GRASP_FAILED, GRASP_SLIPPED, NOT_UPRIGHT, OK, REASONS, TIMEOUT, UNSTABLE, OnStep,
    PrimitiveResult,
)
from hhrc_suite.controllers.runner import (
    GRASP_STREAK, ROT_DAMPING, ROT_GAIN, SERVO_DAMPING, SERVO_GAIN, SETTLE_SPEED, Runner, Target,
)

__all__ = [
    "ArmHandle", "PrimitiveResult", "GraspCheck", "Runner", "Target", "OnStep",
    "reach", "pick", "place", "hand_over", "retreat", "can_grasp", "fold_yaw", "object_yaw", "rot_error", "rot_z",
    "REASONS", "OK", "TIMEOUT", "GRASP_FAILED", "GRASP_SLIPPED", "BLOCKED", "BLOCK_DROPPED", "NOT_UPRIGHT", "UNSTABLE",
    "GRASP_STREAK", "SERVO_GAIN", "SERVO_DAMPING", "ROT_GAIN", "ROT_DAMPING", "SETTLE_SPEED",
]
