"""Physical failure monitoring: reported, never hidden.

Reasons (strings, newest last in ``env.physical_failures``): ``unstable`` (non-finite state or
huge velocities), ``block_off_table:<block>`` (a block fell below the table top),
``human_timeout`` (a script ran past its budget), ``placed_off_slot:<block>`` (h2's block did
not end up in its slot), ``untracked_block:<block>``, ``take_without_contact:<hand>:<block>`` (a hold weld
refused: the hand did not touch the block, ``HHRCBuild.hand_takes``), ``put_back_no_grip:<block>`` (h1 left a
fumbled block it could not grip, tilted or out of the robot's reach, ``human_fumble.leave_stages``).
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.block_state import LOST, ROBOT_SIDE
from hhrc_suite.environments.layout import in_reach
from hhrc_suite.models.arenas import TABLE_TOP_Z

UNSTABLE = "unstable"
MAX_SPEED = 50.0  # m/s or rad/s: any dof faster than this means the simulation blew up
FALLEN_BELOW = 0.03  # m under the table top: a block that low has fallen off the table


def sim_is_unstable(data) -> bool:
    """Non-finite positions or velocities, or a dof faster than ``MAX_SPEED``."""
    return not (np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()) or np.abs(data.qvel).max() > MAX_SPEED


def fallen_blocks(pos: np.ndarray, block_state: np.ndarray) -> np.ndarray:
    """Indices of blocks below the table top not yet marked lost."""
    return np.flatnonzero((pos[:, 2] < TABLE_TOP_Z - FALLEN_BELOW) & (block_state != LOST))


def out_of_reach(pos: np.ndarray, block_state: np.ndarray) -> list[int]:
    """Robot-side (or lost) blocks the robot can no longer pick."""
    return [i for i in range(len(pos)) if block_state[i] in (ROBOT_SIDE, LOST) and not in_reach(pos[i])]
