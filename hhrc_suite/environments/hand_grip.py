"""The stages of a grip with fingers that move (``HHRC_FINGERS=1``, :mod:`hhrc_suite.models.hand_fingers`).

Wherever a hand is to hold a block palm down (h2 taking it at the pass point and setting it on a tower, h1
turning a block over to put it back, the hands of a mis-pass taking it from the table), its fingers and thumb
first close on the block's opposite faces (:func:`grip_stages`: closing, then waiting until both sides press it),
and only then does the hold weld switch on (``env.hand_takes``) or the hand turn over. A hand that lets a block
go opens (``HandDriver.release``) and waits until no finger touches it (:func:`open_stages`) before it moves
off: closed fingers would lift the block by friction. A hand without fingers that move gets no stages: the acts
are then exactly the rigid mitten's.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.human_scripts import Stage

GRIP_WAIT = 10  # control steps a closing hand waits at most for both sides to press the block (they take 2-4)
OPEN_WAIT = 8  # control steps an opening hand waits at most for its fingers to leave the block


def grip_stages(env, hand: str, i: int) -> list[Stage]:
    """``hand`` closes its fingers and thumb on block ``i`` and waits until both press it (none without fingers)."""
    drv = env.scene.drivers[hand]
    if not drv.has_fingers:
        return []
    name = env.blocks[i].name
    return [Stage(f"{hand}_closes", then=lambda: drv.close_on(name)),
            Stage(f"{hand}_grips", until=lambda: drv.fingers_touching(name), min_wait=1, max_wait=GRIP_WAIT)]


def open_stages(env, hand: str, i: int) -> list[Stage]:
    """After ``hand`` let block ``i`` go (its fingers opening): it waits until none touches the block."""
    drv = env.scene.drivers[hand]
    if not drv.has_fingers:
        return []
    name = env.blocks[i].name
    return [Stage(f"{hand}_opens", then=drv.open, until=lambda: not drv.fingers_touch_any(name), min_wait=1,
                  max_wait=OPEN_WAIT)]


def insert_before(stages: list[Stage], name: str, extra: list[Stage]) -> list[Stage]:
    """``stages`` with ``extra`` inserted before the stage called ``name`` (unchanged when ``extra`` is empty)."""
    if not extra:
        return stages
    k = [s.name for s in stages].index(name)
    return stages[:k] + list(extra) + stages[k:]


FINGER_REACH = 0.09  # m: a palm-down hand's closing fingers sweep this far from the block's center on their side ...
THUMB_REACH = 0.075  # ... its thumb this far on the other side ...
SIDE_HALF = 0.055  # ... within this much across (the fingers' half width and a neighbour's half diagonal)


def grip_yaw(env, i: int, yaws, near: float) -> float:
    """Of the face-aligned ``yaws`` of a palm-down hand over block ``i`` on the table, the one whose finger and
    thumb sides have the fewest neighbouring blocks in their sweep (``env.neighbours``), the nearest to ``near`` of
    those. (A put-back pick with its fingers against a neighbour: they stopped at 0.17 rad, the thumb alone
    pushed the block.) Without fingers that move: the nearest to ``near``."""
    yaws = sorted(yaws, key=lambda y: abs((y - near + np.pi) % (2 * np.pi) - np.pi))
    if not env.scene.drivers["h1"].has_fingers:
        return yaws[0]
    pos = env.blocks_pos()
    rel = np.array([pos[j][:2] - pos[i][:2] for j in env.neighbours(i)]).reshape(-1, 2)

    def blocked(yaw):
        u = np.array([np.cos(yaw), np.sin(yaw)])
        along, across = rel @ u, np.abs(rel @ np.array([-u[1], u[0]]))
        near_side = across < SIDE_HALF
        return int(np.any(near_side & (along > 0) & (along < FINGER_REACH))) + int(
            np.any(near_side & (along < 0) & (along > -THUMB_REACH)))

    return min(yaws, key=blocked)  # (min keeps the first, the nearest, among equals)
