"""Robot-agnostic OSC primitives for robosuite (no import of tasks or environments).

``reach``, ``pick``, ``place``, ``hand_over``, ``retreat`` each return a ``PrimitiveResult``;
``apply_model_fixes(env)`` repairs robosuite 1.5.2's Sawyer and Robotiq85 contact defects;
``can_grasp`` and ``gripper_spec`` tell what the gripper can hold, measured from its model;
``grasping(sim, gripper, object_geoms)``: both finger pads touch the object (robosuite's grasp rule, on any env).
"""

from hhrc_suite.controllers.gripper_model import (
    GripperSpec, gripper_spec, held_gaps, measure_gripper, object_width, pad_gap,
)
from hhrc_suite.controllers.model_fixes import apply_model_fixes, self_contacts
from hhrc_suite.controllers.reachability import joint_path_gap
from hhrc_suite.controllers.runner import grasping
from hhrc_suite.controllers.primitives import (
    BLOCK_DROPPED,
    BLOCKED,
    GRASP_FAILED,
    GRASP_SLIPPED,
    NOT_UPRIGHT,
    OK,
    REASONS,
    TIMEOUT,
    UNSTABLE,
    ArmHandle,
    GraspCheck,
    PrimitiveResult,
    can_grasp,
    fold_yaw,
    hand_over,
    object_yaw,
    pick,
    place,
    reach,
    retreat,
)

__all__ = [
    "PrimitiveResult", "ArmHandle", "reach", "pick", "place", "hand_over", "retreat", "fold_yaw", "object_yaw",
    "REASONS", "OK", "TIMEOUT", "GRASP_FAILED", "GRASP_SLIPPED", "BLOCKED", "BLOCK_DROPPED", "NOT_UPRIGHT", "UNSTABLE",
    "apply_model_fixes", "self_contacts", "can_grasp", "GraspCheck", "GripperSpec", "gripper_spec", "measure_gripper",
    "object_width", "pad_gap", "held_gaps", "joint_path_gap", "grasping",
]
