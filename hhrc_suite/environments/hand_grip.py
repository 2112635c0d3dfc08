"""The stages of a grip with fingers that move (:mod:`hhrc_suite.models.hand_fingers`; the default).

Wherever a hand is to hold a block palm down (h2 taking it at the pass point and setting it on a tower, h1
turning a block over to put it back, the hands of a mis-pass taking it from the table), its fingers and thumb
first close on the block's opposite faces (:func:`grip_stages`: closing, then waiting until both sides press it;
h2 then presses it only lightly, ``HandDriver.hold_light``), and only then does the hold weld switch on
(``env.hand_takes``) or the hand turn over. A hand that lets a block go opens (``HandDriver.release``) and waits
until no finger touches it (:func:`open_stages`) before it moves off: closed fingers would lift the block by
friction. A hand without fingers that move (``HHRC_FINGERS=0``) gets no stages: the acts are then exactly the
rigid mitten's.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.contacts import contact_force, geom_ids
from hhrc_suite.environments.human_scripts import Stage

GRIP_WAIT = 10  # control steps a closing hand waits at most for both sides to press the block (they take 2-4)
OPEN_WAIT = 8  # control steps an opening hand waits at most for its fingers to leave the block
GRIP_AGAIN = 2  # a hand about to turn over holding a block, its grip timed out, opens and closes again this often


def grip_stages(env, hand: str, i: int, light: bool = False, again: int = 0) -> list[Stage]:
    """``hand`` closes its fingers and thumb on block ``i`` and waits until both press it (none without fingers);
    ``light``: then they press it only lightly (``HandDriver.hold_light``: h2, which sets it down on a tower flat).
    How the grip ended (both sides pressing, or the ``GRIP_WAIT`` timeout) is what :func:`grip_held` says (the
    driver's ``HandDriver.grip_held``, which these stages set).
    ``again``: a grip that timed out opens and closes again (at most ``again`` times; h1 before it turns over
    holding the block: turned over unpinched, its weld held the block palm down without fingers around it)."""
    drv = env.scene.drivers[hand]
    if not drv.has_fingers:
        return []
    name = env.blocks[i].name

    def close():
        drv.grip_held = False
        drv.close_on(name)

    def gripped():  # timed out, ``again``: it opens and closes again (into the running script, after this stage)
        drv.grip_held = drv.fingers_touching(name)
        if light:
            drv.hold_light()
        if again > 0 and not drv.grip_held:
            from hhrc_suite.environments.human_retake import insert_next  # (it builds on this module)

            insert_next(env.script, open_stages(env, hand, i) + grip_stages(env, hand, i, light, again - 1))

    return [Stage(f"{hand}_closes", then=close),
            Stage(f"{hand}_grips", until=lambda: drv.fingers_touching(name), then=gripped, min_wait=1,
                  max_wait=GRIP_WAIT)]


def grip_held(env, hand: str) -> bool:
    """``hand``'s last grip (:func:`grip_stages`) ended with its fingers and thumb both pressing the block (not on the
    ``GRIP_WAIT`` timeout); True without fingers that move. A take after a timed-out grip is refused as one
    without contact is (``human_retake``): it welded on the thumb's touch alone, palm down (task seed 8, episode 12)."""
    drv = env.scene.drivers[hand]
    return not drv.has_fingers or drv.grip_held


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


NEIGHBOUR_PRESS = 1.0  # N: a reaching hand with fingers that move stops once it presses another block this hard


def presses_other(env, hand: str, i: int, force: float = NEIGHBOUR_PRESS) -> bool:
    """``hand`` (any part of it) presses a block other than ``i`` with at least ``force`` N now."""
    others = [g for j, b in enumerate(env.blocks) if j != i for g in b.contact_geoms]
    hand_geoms = geom_ids(env.sim, env.scene.drivers[hand].hand_geoms)
    return contact_force(env.sim, hand_geoms, geom_ids(env.sim, others)) >= force


def reach_touched(env, hand: str, i: int) -> bool:
    """A hand reaching down onto block ``i`` stops: its palm touches it or, with fingers that move, it presses a
    neighbour (its wrist, on a neighbour beside a tumbled block, pressed it 4.1 mm into the table, task seed 4 random
    task 18); its fingers then close on the block from there."""
    return env.palm_touches(hand, i) or (env.scene.drivers[hand].has_fingers and presses_other(env, hand, i))


# h1's fingers and thumb, palm down, closed on a block it holds and opening once it let go: points of their sweep
# as (x, y, radius, depth below the palm's surface) in the palm-up hand frame (human_hand_fingers.xml: the finger
# hinge at x 0.044 and the thumb's at -0.044, both 1.1 cm under the palm's surface; the fingers 4.1 cm long, the
# thumb 2.9), at the closed angle and on the way open
def _sweep_points() -> np.ndarray:
    pts = []
    for theta in (0.4, 0.8, 1.2, 1.6, 1.9):
        for rho in (0.02, 0.041):
            for y, r in ((-0.029, 0.0085), (-0.0095, 0.0088), (0.0095, 0.0085), (0.028, 0.0075)):
                pts.append((0.044 + rho * np.cos(theta), y, r, rho * np.sin(theta) - 0.011 + r))
        for rho in (0.015, 0.029):
            pts.append((-0.044 - rho * np.cos(theta), 0.0, 0.0095, rho * np.sin(theta) - 0.011 + 0.0095))
    pts = np.array(pts)
    return pts[pts[:, 3] > 0.0]


SWEEP_POINTS = _sweep_points()


def fingers_let_go_height(env, spot_xy, i: int) -> float:
    """Block bottom over the table (m) from which h1, palm down at its yaw over ``spot_xy``, lets block ``i`` go
    with every point of its closed and opening fingers and thumb that is over a neighbour above that neighbour's
    top (0 with none, or without fingers that move): as ``layout.let_go_height`` does for the rigid hand's parts.
    (Set down beside a neighbour, the closed middle finger went 4.0 mm into it, task seed 4 random task 4.)"""
    if not env.h1.has_fingers:
        return 0.0
    from hhrc_suite.environments.layout import HAND_ROOM, LET_GO_CLEAR
    from hhrc_suite.models.arenas import H1_YAW, TABLE_TOP_Z
    from hhrc_suite.models.blocks import BLOCK_HALF_SIZE

    pos = env.blocks_pos()
    others = np.array([pos[j][:2] for j in env.neighbours(i) if pos[j][2] < TABLE_TOP_Z + 0.1]).reshape(-1, 2)
    if not len(others):
        return 0.0
    c, s = np.cos(H1_YAW), np.sin(H1_YAW)
    x, y = SWEEP_POINTS[:, 0], -SWEEP_POINTS[:, 1]  # palm down, the hand's y is mirrored
    xy = np.asarray(spot_xy, float)[:2] + np.stack([c * x - s * y, s * x + c * y], axis=1)
    d = np.linalg.norm(xy[:, None, :] - others[None], axis=2)
    over = np.any(d - SWEEP_POINTS[:, 2:3] - 1.2 * BLOCK_HALF_SIZE < HAND_ROOM, axis=1)
    if not np.any(over):
        return 0.0
    return float(np.max(SWEEP_POINTS[over, 3]) + LET_GO_CLEAR)
