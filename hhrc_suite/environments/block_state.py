"""Where each block of ``HHRCBuild`` is in the game (``env.block_state[i]``)."""

ROBOT_SIDE, IN_H1, IN_H2, PLACED_STATE, LOST = range(5)
BLOCK_STATE_NAMES = ("robot_side", "in_h1", "in_h2", "placed", "lost")
