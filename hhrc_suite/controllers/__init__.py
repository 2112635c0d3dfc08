"""Robot-agnostic OSC primitives for robosuite (no import of tasks or environments).

``reach``, ``pick``, ``place``, ``hand_over``, ``retreat`` each return a ``PrimitiveResult``.
"""

from hhrc_suite.controllers.primitives import (
    BLOCK_DROPPED,
    GRASP_FAILED,
    GRASP_SLIPPED,
    NOT_UPRIGHT,
    OK,
    REASONS,
    TIMEOUT,
    UNSTABLE,
    ArmHandle,
    PrimitiveResult,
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
    "REASONS", "OK", "TIMEOUT", "GRASP_FAILED", "GRASP_SLIPPED", "BLOCK_DROPPED", "NOT_UPRIGHT", "UNSTABLE",
]
