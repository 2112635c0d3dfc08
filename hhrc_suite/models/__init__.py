"""MJCF assets and their robosuite object classes: blocks, human hands, the HHRC arena, the scene.

``hhrc_suite.models.palette`` is free of robosuite and mujoco imports (the task core imports it);
the robosuite classes below are loaded lazily on first access.
"""

from hhrc_suite.models.palette import COLOR_NAMES, PALETTE

_LAZY = {
    "BlockObject": "hhrc_suite.models.blocks",
    "BLOCK_HALF_SIZE": "hhrc_suite.models.blocks",
    "block_is_upright": "hhrc_suite.models.blocks",
    "HumanHandObject": "hhrc_suite.models.hands",
    "HandDriver": "hhrc_suite.models.hands",
    "add_hand_to_world": "hhrc_suite.models.hands",
    "min_jerk": "hhrc_suite.models.hands",
    "yaw_quat": "hhrc_suite.models.hands",
    "palm_down_quat": "hhrc_suite.models.hands",
    "quat_mul": "hhrc_suite.models.hands",
    "HHRCScene": "hhrc_suite.models.scene",
    "HHRCArena": "hhrc_suite.models.arenas",
    "build_slot_positions": "hhrc_suite.models.arenas",
}

__all__ = ["PALETTE", "COLOR_NAMES", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'hhrc_suite.models' has no attribute {name!r}")
