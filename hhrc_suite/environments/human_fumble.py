"""The act of a drop: h1 fumbles the block, which slips off its palm and falls where physics takes it.

By default (``FUMBLE_AT`` "pass") it does so at the pass point (:mod:`~hhrc_suite.environments.human_pass_fumble`,
which reuses this module's turn and put-back); ``HHRC_FUMBLE_AT=spot`` gives the act described here, beside a spot.

After the gripper has let go and gone home, h1, palm up with the block resting in its palm (its
fingers ``FUMBLE_PITCH`` down, so its forearm is level), starts off from its hand-over pose over the
robot's area (around the gripper at home: the block's top met its fingers) to beside a free spot
(``env.free_spot``: the spot a put-back would use, clear of the other blocks and of the gripper's
home, with room for the robot's fingers, here also with h1's forearm clear of h2's towers) and
comes down until its lowest part is ``TABLE_CLEAR`` over the table (or over a neighbour's top; raised
so, it starts its turn as low as the turn allows and rises as it turns, ``turn_start``; with
``HHRC_FUMBLE_COME_DOWN=1`` it may instead start as high as its palm-up pose needs and come down as it turns,
whichever is lower where the block leaves the palm: ``turn_heights``).
There its hold weld lets go and it turns its palm over toward its little finger (``FUMBLE_ROLL``):
the block, held by friction only, slides down the palm and off its edge, ~1 cm over the table, and
falls beside the hand. No weld and no script places it: it lies where it lands, and the game reads
it from there (``ROBOT_SIDE``; a block lying on another face is seen by its most horizontal axis).
Once it is off, the hand draws away and up, waits for the blocks to be still, turns palm up and goes
back the way it came. Where the block came to rest out of the robot's reach or not upright (leaning
on a neighbour), h1 picks it up from the table (palm down, until its palm touches) and puts it back
on a free spot, as after a refusal; it takes the block only touching it with fingers and thumb around it, else it
reaches again at another yaw or leaves the block (``put_back_stages``: its reach had stopped on a neighbour over the
block and the weld took it across an 8.9 mm gap, task seed 9 random task 1). Where no spot keeps h1's forearm clear of
the towers, the drop is the low put-down drop of ``put_down_script`` (``drop=True``).

At the pass point (``FUMBLE_AT``, ``HHRC_FUMBLE_AT=pass``): the act of
:mod:`~hhrc_suite.environments.human_pass_fumble`, where the block slips from h1's turning palm where h2 would
take it and falls ~20 cm to the table. Until 2026-12-24's fourteenth session this docstring said a block
fumbled there "could not be picked again" (the pass point, x 0.17, is out of the robot's reach, x <= 0.06);
but the put-back below already picks a block up from wherever it lies, so there h1 always puts it back (the
block back on the robot's side, as the game's drop has it), at the cost of the put-back's control steps.

Why over the little finger's side, not over the fingertips: tipped fingers down
(the 2026-12-24 prototype), the block caught on the curled fingertips (at 65 deg it stayed on them;
at 85 deg it tumbled over them at ~1 m/s, grazing them 3.6 mm), and the forearm swung up into h2's
hand. Turned over the little finger's side, the palm has no lip and the forearm stays low; turned at
its final height (rather than coming down as it turns), the block leaves the palm ~1 cm over the
table (coming down, it left from 3-5 cm, 3-5 mm into the table in 1 of ~20).
"""

from __future__ import annotations

import os

import numpy as np

from hhrc_suite.environments.block_state import IN_H1, ROBOT_SIDE
from hhrc_suite.environments.hand_grip import grip_stages, grip_yaw, open_stages
from hhrc_suite.environments.human_acts import (
    FLIP_Z,
    LET_GO_WAIT,
    PUT_DOWN_TAIL,
    face_aligned_yaw,
    put_down_script,
    robot_let_go,
    rotation,
    touch_down_stages,
)
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.environments.layout import forearm_clearance, in_reach
from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS, H2_YAW, HANDOVER_POS, TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE, block_is_upright
from hhrc_suite.models.hands import PALM_HALF_SIZE, PALM_TOP_Z, palm_down_quat, quat_mul, slerp, yaw_quat

FUMBLE_ROLL = np.deg2rad(90.0)  # h1 turns its palm this far over toward its little finger (that side has no lip)
# palm up, h1's fingers this far down: its forearm level (palm up and level it sinks 6 cm to the elbow)
FUMBLE_PITCH = np.deg2rad(12.0)
FUMBLE_ROLL_STEPS = 10  # control steps of the turn (before HUMAN_PACE; in 6 the block flew off: 6-8 mm into the table)
FUMBLE_Z = 0.0  # m: h1's hand origin this high once turned; 0: as low as its lowest part allows (TABLE_CLEAR) ...
TABLE_CLEAR = 0.005  # m: ... its lowest part (the palm's edge) this far over the table
LEVEL_Z = 0.905  # m: ... and this high palm up (its forearm hangs 9.4 cm below the palm toward the elbow)
HAND_CLEAR = 0.006  # m: a part of the hand over a neighbouring block stays this far over its top (and over its disc)
# m: the spot this far beside the palm's center on its little finger's side (the block comes to rest 1.4 cm from it on
# average; at 5 cm it came to rest 5.3 cm beyond, against neighbours)
FUMBLE_AIM = 0.10
FUMBLE_REACH_STEPS = 16  # control steps from the hand-over pose to over the spot (before HUMAN_PACE)
FUMBLE_LOWER_STEPS = 6  # control steps down to there (before HUMAN_PACE)
FUMBLE_PULL = 0.03  # m: once the block is off, the hand draws this far away from it ...
FUMBLE_PULL_UP = 0.03  # m: ... and up
FUMBLE_PULL_STEPS = 4  # ... in this many control steps (before HUMAN_PACE)
FUMBLE_SLIP_WAIT = 16  # control steps it waits at most, turned, for the block to leave its palm
FUMBLE_SETTLE = 40  # control steps h1 waits at most for the blocks to come to rest
# HHRC_FUMBLE_COME_DOWN=1: a turn raised for the palm-up pose alone comes down as it turns (``turn_heights``);
# opt-in: on task seeds 2 and 3 it took 5 of 7 deep landings under 3 mm, on fresh seeds 4 and 5 it made two new
# ones (3.6, 4.3 mm) where the default had none (docs/physics.md, tenth session, physics helper)
FUMBLE_COME_DOWN = os.environ.get("HHRC_FUMBLE_COME_DOWN", "0") == "1"
# HHRC_FUMBLE_AT=pass (the default): the drop is a fumble at the pass point (human_pass_fumble.py: the block slips
# from h1's hand where h2 would take it, falls to the table, and h1 puts it back on the robot's side); spot: beside a
# free spot, this module's fumble_script (the default before 2026-12-24's fourteenth session). It costs x1.06-1.21
# control steps in drop episodes (docs/physics.md, fourteenth session, passdrop)
FUMBLE_AT = os.environ.get("HHRC_FUMBLE_AT", "pass")


def palm_edge_points(step: float = 0.012) -> np.ndarray:
    """Points every ``step`` m or less along the 12 edges of h1's palm box (hand frame, radius 0): its corners
    alone missed a neighbour's top under the middle of an edge (the turned palm 5 mm into it, task seed 2)."""
    half = np.array([*PALM_HALF_SIZE, PALM_TOP_Z])
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * half
    pts = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.count_nonzero(corners[a] != corners[b]) != 1:
                continue  # not an edge
            n = int(np.ceil(np.linalg.norm(corners[b] - corners[a]) / step))
            pts += [corners[a] + t * (corners[b] - corners[a]) for t in np.linspace(0.0, 1.0, n + 1)]
    return np.unique(np.round(pts, 6), axis=0)


# the low parts of h1's hand turned over toward the little finger (palm-up hand frame, human_hand.xml): the palm's
# edges, the little and ring fingers, the wrist and the forearm, as (x, y, z, radius)
HAND_POINTS = np.array([
    *[(x, y, z, 0.0) for x, y, z in palm_edge_points()],
    (0.1160, -0.0095, 0.0359, 0.0088), (0.1094, -0.029, 0.0326, 0.0085), (0.05, -0.078, 0.032, 0.0095),
    (0.0796, -0.029, 0.005, 0.0085), (0.0832, -0.0095, 0.0055, 0.0088), (0.044, -0.029, 0.0, 0.0085),
    (-0.02, -0.036, -0.002, 0.0105), (0.008, -0.062, 0.004, 0.0105), (0.032, -0.074, 0.016, 0.0095),
    (0.0725, 0.028, 0.004, 0.0075), (0.0891, 0.028, 0.0136, 0.0075), (0.0963, 0.028, 0.0261, 0.0075),
    (0.0796, 0.0095, 0.005, 0.0085), (0.1004, 0.0095, 0.017, 0.0085), (0.1094, 0.0095, 0.0326, 0.0085),
    (-0.050, 0.0, -0.004, 0.030), (-0.085, 0.0, -0.010, 0.034), (-0.16, 0.0, -0.025, 0.034),
    (-0.24, 0.0, -0.042, 0.034), (-0.33, 0.0, -0.060, 0.034),
])
H2_MAKE_WAY = np.array([0.0, 0.0, 0.10])  # m: h2's waiting hand this far up while h1's forearm is over the robot's area
# m (xy): h1's forearm axis, palm up, this far from a tower's place (its radius 3.4 cm, a block's half diagonal 3.2,
# and turned, the forearm swings 6 cm toward them)
TOWER_CLEAR = 0.15
# m (xy): h1's hand and forearm where it fumbles this far from the gripper's home (HOME_KEEP_CLEAR 0.14 and the 3 cm
# pull toward the thumb)
GRIP_TURN_CLEAR = 0.15
# m (xy): h1 turns palm up again this far from the gripper's home (its thumb rises ~8 cm: at 13 cm it touched the
# finger, 13.5 N)
TURN_BACK_CLEAR = 0.18
# m (xy): the block in h1's palm passes the gripper at home this far from it (its top meets the fingers)
GRIP_CLEAR = 0.10


def level_quat() -> np.ndarray:
    """h1's palm-up pose at its yaw, its fingers ``FUMBLE_PITCH`` down (its forearm level, not sinking to the elbow)."""
    return quat_mul(yaw_quat(H1_YAW), np.array([np.cos(FUMBLE_PITCH / 2), 0.0, np.sin(FUMBLE_PITCH / 2), 0.0]))


def rolled_quat(roll: float = FUMBLE_ROLL) -> np.ndarray:
    """h1's palm-up pose at its yaw turned ``roll`` over toward its little finger (about the hand's own x axis;
    its fingers level again: pitched, turned on its side, its fingertips were its lowest part)."""
    return quat_mul(yaw_quat(H1_YAW), np.array([np.cos(-roll / 2), np.sin(-roll / 2), 0.0, 0.0]))


def _height_over(quat, origin_xy, others) -> float:
    """The lowest origin height (m) at which the hand at ``quat`` over ``origin_xy`` keeps ``TABLE_CLEAR`` over
    the table and ``HAND_CLEAR`` over the tops of the blocks at ``others`` (xy) it is over."""
    pts = HAND_POINTS[:, :3] @ rotation(quat).T
    z = TABLE_TOP_Z + TABLE_CLEAR - float(np.min(pts[:, 2] - HAND_POINTS[:, 3]))
    if len(others):
        d = np.linalg.norm(origin_xy + pts[:, None, :2] - others[None], axis=2)  # (points, neighbours)
        over = np.any(d < BLOCK_HALF_SIZE * np.sqrt(2) + HAND_POINTS[:, 3:4] + HAND_CLEAR, axis=1)
        if np.any(over):  # those parts over a neighbour's top: the height that keeps them clear of it
            need = TABLE_TOP_Z + 2 * BLOCK_HALF_SIZE + HAND_CLEAR + HAND_POINTS[over, 3] - pts[over, 2]
            z = max(z, float(np.max(need)))
    return z


def turn_start(origin, neighbours) -> np.ndarray:
    """Where a hand raised over a neighbour (``origin``: turned, from :func:`fumble_pose`) starts its turn: as low
    as keeps every part clear of the table and the neighbours' tops at every phase of the turn (its target moves
    up as it turns, on the same time scale). Raised 2.2 cm by its fingertips, which come over the neighbour only
    as the palm turns, the block left the palm ~3.5 cm over the table and hit it on its edge (4.4 mm)."""
    return turn_heights(origin, neighbours, end_z=origin[2])[0]


TURN_PHASES = np.linspace(0.0, 1.0, 21)  # the turn's phases (slerp fractions) at which the parts are checked
RELEASE_PHASES = (0.2, 0.5)  # the block leaves the turning palm between these phases (2-3 of its 6 control steps)


def turn_heights(origin, neighbours, end_z=None):
    """The start and end of a turn raised over neighbours (``origin`` from :func:`fumble_pose`, raised for the
    palm-up pose and the turned one alike): (start, end) origins whose straight path, on the turn's time scale,
    keeps every part clear of the table and the neighbours' tops at every phase, and is lowest where the block
    leaves the palm (``RELEASE_PHASES``). A neighbour under the palm-up hand's thumb side, which rises as the palm
    turns, raised the turned hand too: the block left the palm ~8 cm over its resting height and hit the table
    corner first at ~0.94 m/s (3.3-4.4 mm, task seeds 2 and 3); now the hand comes down as it turns where it can.
    ``end_z``: the end's height fixed (:func:`turn_start`)."""
    others = np.asarray(neighbours, float).reshape(-1, 2)
    q0, q1 = level_quat(), rolled_quat()
    need = np.array([_height_over(slerp(q0, q1, s), origin[:2], others) for s in TURN_PHASES])
    ends = [float(end_z)] if end_z is not None else np.linspace(need[-1], max(origin[2], need[-1]), 41)
    best = None
    for z1 in ends:
        z0 = max([need[0]] + [(n - s * z1) / (1.0 - s) for s, n in zip(TURN_PHASES[1:-1], need[1:-1])])
        z0 = min(z0, float(origin[2]))  # never over the origin fumble_pose found (as turn_start always did)
        high = max(z0 + s * (z1 - z0) for s in RELEASE_PHASES)
        if best is None or high < best[0] - 1e-9:
            best = (high, z0, z1)
    _, z0, z1 = best
    return np.array([origin[0], origin[1], z0]), np.array([origin[0], origin[1], z1])


def fumble_pose(spot_xy, hold_x: float = 0.0, neighbours=()) -> np.ndarray:
    """h1's hand origin, turned, for a fumble onto ``spot_xy``: the spot ``FUMBLE_AIM`` beside the block
    (its center ``hold_x`` along the fingers from the palm's) on the little finger's side, at ``FUMBLE_Z``,
    or higher where a low part of the hand is over a neighbouring block (centers ``neighbours``, xy)."""
    fwd = np.array([np.cos(H1_YAW), np.sin(H1_YAW)])
    side = np.array([-np.sin(H1_YAW), np.cos(H1_YAW)])  # the hand's +y (little finger) palm up
    origin_xy = np.asarray(spot_xy, float)[:2] - FUMBLE_AIM * side - hold_x * fwd
    others = np.asarray(neighbours, float).reshape(-1, 2)
    z = max(_height_over(q, origin_xy, others) for q in (level_quat(), rolled_quat()))
    return np.array([origin_xy[0], origin_xy[1], z])


def around_the_gripper(start, end, grip) -> np.ndarray:
    """A waypoint between ``start`` and ``end`` (h1's hand, palm up) whose straight legs keep ``GRIP_CLEAR``
    (xy) from the gripper at ``grip``: the straight path's middle where it does, else the path's point
    nearest the gripper pushed out to that distance (on the side it passes)."""
    a, b, g = np.asarray(start, float), np.asarray(end, float), np.asarray(grip, float)
    ab = b[:2] - a[:2]
    t = float(np.clip(np.dot(g[:2] - a[:2], ab) / max(np.dot(ab, ab), 1e-12), 0.0, 1.0))
    near = a[:2] + t * ab
    d = near - g[:2]
    z = a[2] + t * (b[2] - a[2])
    if np.linalg.norm(d) >= GRIP_CLEAR:
        return np.array([*(0.5 * (a[:2] + b[:2])), 0.5 * (a[2] + b[2])])
    u = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([1.0, 0.0])
    return np.array([*(g[:2] + 1.2 * GRIP_CLEAR * u), z])


def clear_of(grip_xy, p, r: float) -> np.ndarray:
    """``p`` pushed out (xy) from the gripper's home at ``grip_xy`` to at least ``r`` from it."""
    p = np.array(p, float)
    d = p[:2] - np.asarray(grip_xy, float)[:2]
    n = float(np.linalg.norm(d))
    if n < r:
        p[:2] = np.asarray(grip_xy, float)[:2] + (d / n if n > 1e-9 else np.array([1.0, 0.0])) * r
    return p


PUT_BACK_TRIES = 2  # h1 reaches down for a block to put back at most this often, each time at another grip yaw


def put_back_gripped(env, i: int) -> bool:
    """h1's hand touches block ``i`` (no gap) and, with fingers that move, its fingers and thumb both press it."""
    drv = env.scene.drivers["h1"]
    return env.hand_touches("h1", i) and (not drv.has_fingers or drv.fingers_touching(env.blocks[i].name))


def forearm_clears_gripper(env, i: int, yaw: float) -> bool:
    """h1's forearm, its palm down at ``yaw`` over block ``i``, keeps ``GRIP_CLEAR`` (xy) from the gripper at home
    (the forearm runs ``FOREARM_LENGTH`` from the palm away from the fingers). Turned 82 deg from h1's own yaw to
    reach again, its forearm ran 1 cm under the gripper at home and rose into its finger (0.82 N, task seed 10)."""
    return forearm_clearance(env.scene.block_pos(i), env.home_eef_pos, yaw) >= GRIP_CLEAR


def untried_face_yaws(env, i: int, near: float, tried) -> list[float]:
    """Block ``i``'s palm-down yaws aligned to its faces about ``near`` (the aligned one and a quarter turn either
    side), less those within 45 deg of one in ``tried``."""
    yaw = face_aligned_yaw(env.scene.block_xmat(i), near)
    return [y for y in (yaw - np.pi / 2, yaw, yaw + np.pi / 2)
            if all(abs((y - t + np.pi) % (2 * np.pi) - np.pi) > np.pi / 4 for t in tried)]


def put_back_yaws(env, i: int, info: dict) -> list[float]:
    """Block ``i``'s face-aligned palm-down yaws not tried yet (``info["tried"]``) whose forearm clears the gripper."""
    return [y for y in untried_face_yaws(env, i, H1_YAW, info.get("tried", ())) if forearm_clears_gripper(env, i, y)]


def put_back_yaw(env, i: int, info: dict) -> float:
    """The palm-down yaw of h1's reach for block ``i``: of ``put_back_yaws``, the one with the fewest neighbours in
    its fingers' and thumb's sweep (``grip_yaw``); none left: the face-aligned yaw nearest h1's own."""
    yaw = face_aligned_yaw(env.scene.block_xmat(i), H1_YAW)
    return grip_yaw(env, i, put_back_yaws(env, i, info) or (yaw,), H1_YAW)


def put_back_stages(env, i: int, info: dict, box: dict | None = None, attempt: int = 0) -> list[Stage]:
    """h1 picks block ``i`` up from the table (palm down, turned to its faces, until its palm touches it)
    and puts it back on a free spot, as after a refusal (from the put-down's carry on). It takes the block only
    touching it with fingers and thumb around it (``put_back_gripped``); else it opens, rises and reaches again at
    another face-aligned yaw (``PUT_BACK_TRIES`` in all; only yaws whose forearm clears the gripper at home,
    ``put_back_yaws``), or leaves the block (``leave_stages``). ``box["script"]``:
    the running script (its remaining stages are replaced then); ``attempt``: the reaches made before this one."""
    h1 = env.h1
    q_up, q_down = yaw_quat(H1_YAW), palm_down_quat(H1_YAW)
    high = np.array([HANDOVER_POS[0], HANDOVER_POS[1], FLIP_Z])
    box = {} if box is None else box

    def over_block(dz, steps):
        def move():
            yaw = put_back_yaw(env, i, info)  # fingers that move: the side clear of neighbours
            info["q"], info["yaw"] = palm_down_quat(yaw), yaw
            lift = np.array([0, 0, BLOCK_HALF_SIZE + PALM_TOP_Z - 0.003 + dz])
            return env.scene.block_pos(i) + lift, info["q"], steps
        return move

    def takes():
        info.setdefault("tried", []).append(info["yaw"])
        if put_back_gripped(env, i) and env.hand_takes("h1", i, "table"):
            env.block_state[i] = IN_H1
            return
        again = attempt + 1 < PUT_BACK_TRIES and put_back_yaws(env, i, info) and not (
            in_reach(env.scene.block_pos(i)) and block_is_upright(env.scene.block_xmat(i)))
        if again:
            continue_with(box["script"], retry_stages(env, i, info, box, attempt + 1), PUT_DOWN_TAIL)
        else:
            continue_with(box["script"], leave_stages(env, i, info), "pb_leave_turn")

    stages = [Stage("pb_high", {"h1": lambda: (high, q_up, 10)}),
              Stage("pb_turn_over", {"h1": lambda: (high, q_down, 14)})] if attempt == 0 else []
    stages += [Stage("pb_over", {"h1": over_block(0.06, 14)}, until=env.arm_at_home, max_wait=LET_GO_WAIT),
               *touch_down_stages(env, "h1", i, over_block),
               *grip_stages(env, "h1", i),  # fingers that move close on it before the weld switches on
               Stage("pb_takes", then=takes, min_wait=1),
               Stage("pb_lifts", {"h1": lambda: (h1.target_pos + np.array([0, 0, 0.05]), info["q"], 6)})]
    back = put_down_script(env, i, env.free_spot(i), drop=False, name="fumble_put_back").stages
    return stages + back[[st.name for st in back].index("carry"):]


def continue_with(script: HumanScript, rest: list[Stage], tail: str) -> None:
    """The running ``script``'s stages after the current one become ``rest``; its tail starts at the stage named
    ``tail`` and its budget grows by theirs."""
    script.stages[script.stage_index + 1:] = rest
    script.tail_from = [s.name for s in script.stages].index(tail)
    script.budget += sum(s.budget() for s in rest)


def up_from_block_stages(env, i: int, info: dict) -> list[Stage]:
    """h1, its grip on block ``i`` failed, opens its fingers and rises 6 cm off the block."""
    return [*open_stages(env, "h1", i),
            Stage("pb_up", {"h1": lambda: (env.h1.target_pos + np.array([0, 0, 0.06]), info["q"], 6)})]


def retry_stages(env, i: int, info: dict, box: dict, attempt: int) -> list[Stage]:
    """A grip on block ``i`` that failed: h1 opens, rises and reaches for it again (at a yaw not tried yet)."""
    info["retries"] = info.get("retries", 0) + 1
    return up_from_block_stages(env, i, info) + put_back_stages(env, i, info, box, attempt)


def leave_stages(env, i: int, info: dict) -> list[Stage]:
    """h1 leaves block ``i`` where it lies (its grips failed, or the block now stands upright in the robot's
    reach): it opens, rises, goes back high over its own side the way it came, turns palm up and goes home. A block
    left out of the robot's reach ends the episode by the game's rule for a block out of play (``BuildEnv._cut_short``:
    truncated, charged ``tasks.truncation``); one left so, or tilted, is reported (``put_back_no_grip:<block>``)."""
    name = env.blocks[i].name
    if not (in_reach(env.scene.block_pos(i)) and block_is_upright(env.scene.block_xmat(i))):
        env.report_failure(f"put_back_no_grip:{name}")
    info["left"] = True
    q_up, q_down = yaw_quat(H1_YAW), palm_down_quat(H1_YAW)
    home = np.array(HANDOVER_POS, float)
    high = np.array([home[0], home[1], FLIP_Z])
    rest2, q2_up = np.array(H2_REST_POS, float), yaw_quat(H2_YAW)
    return [*up_from_block_stages(env, i, info),
            Stage("pb_leave_back", {"h1": lambda: (high, q_down, 14)}),  # the way it came (``pb_over``)
            Stage("pb_leave_turn", {"h1": lambda: (high, q_up, 12)}),
            Stage("pb_leave_home", {"h1": lambda: (home, q_up, 8), "h2": lambda: (rest2, q2_up, 8)},
                  until=lambda: env.blocks_speed() < 0.02, max_wait=30)]


def must_put_back(env, i: int) -> bool:
    """Whether h1 must pick up the fumbled block ``i``, now still, and put it back: out of the robot's reach or not
    upright (leaning on a neighbour). A block off the table is reported as a failure and is not put back."""
    p = env.scene.block_pos(i)
    if p[2] < TABLE_TOP_Z - 0.02:
        env.report_failure(f"block_off_table:{env.blocks[i].name}")
        return False
    return not in_reach(p) or not block_is_upright(env.scene.block_xmat(i))


def where_it_lies(env, i: int, box: dict, info: dict):
    """The check once the fumbled block ``i`` is still (``box["script"]``: the fumble's script): off the
    table, a failure; out of the robot's reach or not upright (leaning on a neighbour), h1 picks it up
    and puts it back before it goes home (the put-back's stages replace the rest of the script)."""
    def check():
        if must_put_back(env, i):
            script = box["script"]
            info["put_back"] = True
            palm_up = script.stages[script.stage_index + 1]
            # then pick-up, put-back
            continue_with(script, [palm_up] + put_back_stages(env, i, info, box), PUT_DOWN_TAIL)
    return check


def fumble_script(env, i: int) -> HumanScript:
    """Block ``i`` (in h1's palm) slips off h1's turning palm beside a free spot of the robot's area."""
    h1, name = env.h1, env.blocks[i].name
    q_up, q_turn = yaw_quat(H1_YAW), rolled_quat()
    q2_up, rest2 = yaw_quat(H2_YAW), np.array(H2_REST_POS, float)
    home = np.array(HANDOVER_POS, float)
    pos = env.blocks_pos()
    hold_x = float(h1.hold_offset(name)[0])
    # h1's forearm, low over the table and swinging toward the robot's left as the palm turns, keeps clear
    # of h2's towers (reaching to a spot at the robot's left, it swept the first block of a tower off its place)
    shift = (FUMBLE_AIM * np.array([-np.sin(H1_YAW), np.cos(H1_YAW)])
             + hold_x * np.array([np.cos(H1_YAW), np.sin(H1_YAW)]))
    towers = env.part_places()
    # ... and of the gripper at home (turning back palm up beside it, h1's thumb rose into its finger: 50 N)
    grip = np.asarray(env.home_eef_pos, float)[:2]
    spot = env.free_spot(i, avoid=[(p + shift, TOWER_CLEAR) for p in towers] + [(grip + shift, GRIP_TURN_CLEAR)])
    near = np.asarray([pos[j][:2] for j in env.neighbours(i) if pos[j][2] < TABLE_TOP_Z + 0.1], float).reshape(-1, 2)
    origin = fumble_pose(spot, hold_x, near)
    low, end = origin, origin
    if origin[2] > fumble_pose(spot, hold_x)[2] + 1e-6:  # raised over a neighbour
        low, end = turn_heights(origin, near) if FUMBLE_COME_DOWN else (turn_start(origin, near), origin)
    if (towers and min(forearm_clearance(origin, p) for p in towers) < TOWER_CLEAR
            or forearm_clearance(origin, grip) < GRIP_TURN_CLEAR):  # none found: a low drop
        script = put_down_script(env, i, spot, drop=True, name="drop")
        script.fumble = {"spot": spot, "origin": origin, "put_back": False, "fallback": True}
        return script
    info = {"spot": spot, "origin": origin, "put_back": False, "fallback": False}
    box = {}
    side = np.array([-np.sin(H1_YAW), np.cos(H1_YAW), 0.0])

    def on_table():  # the block's center less than 1 cm over a block lying on the table
        return env.scene.block_pos(i)[2] < TABLE_TOP_Z + BLOCK_HALF_SIZE + 0.01

    def let_go():  # the weld lets go: the block lies in the open palm, held by friction only
        h1.release(name)
        env.block_state[i] = ROBOT_SIDE

    let_go_and_home = robot_let_go(env, i)
    q_level = level_quat()
    over = np.array([origin[0], origin[1], max(LEVEL_Z, origin[2])])  # (low is never above origin)
    via = around_the_gripper(np.array(HANDOVER_POS, float), over, env.home_eef_pos)
    pulled = end - FUMBLE_PULL * side + np.array([0.0, 0.0, FUMBLE_PULL_UP])
    stages = [
        Stage("robot_lets_go", until=lambda: let_go_and_home() and env.arm_at_home(), min_wait=3, max_wait=LET_GO_WAIT),
        # palm up, low over the robot's area to beside the spot (h2's waiting hand up, out of the way of
        # h1's forearm, as for a put-down)
        Stage("reach", {"h1": lambda: (via, q_level, FUMBLE_REACH_STEPS // 2),
                        "h2": lambda: (rest2 + H2_MAKE_WAY, q2_up, FUMBLE_REACH_STEPS)}),
        Stage("over_spot", {"h1": lambda: (over, q_level, FUMBLE_REACH_STEPS // 2)}),
        # down to just over the table (its lowest part TABLE_CLEAR over it, or over a neighbour's top; raised
        # over a neighbour, only as low as keeps it clear of it through the turn: ``turn_start``)
        Stage("lowers", {"h1": lambda: (low, q_level, FUMBLE_LOWER_STEPS)}, then=let_go),
        # it turns its palm over toward its little finger ...
        Stage("turn", {"h1": lambda: (end, q_turn, FUMBLE_ROLL_STEPS)}),
        # the block slides off the palm's edge ...
        Stage("slips", until=lambda: not env.hand_touches("h1", i) and on_table(), max_wait=FUMBLE_SLIP_WAIT),
        # ... and the hand draws away from it and up (held low, a block leaning on it stayed wedged)
        Stage("pulls_back", {"h1": lambda: (pulled, q_turn, FUMBLE_PULL_STEPS)}),
        Stage("lands", until=lambda: not env.hand_touches("h1", i) and env.blocks_speed() < 0.02, min_wait=2,
              max_wait=FUMBLE_SETTLE, then=where_it_lies(env, i, box, info)),
        # palm up again, then back to its hand-over pose the way it came (around the gripper at home)
        Stage("turn_back", {"h1": lambda: (clear_of(grip, np.array([pulled[0], pulled[1], max(over[2], pulled[2])]),
                                                    TURN_BACK_CLEAR), q_up, 8)}),
        Stage("back_via", {"h1": lambda: (around_the_gripper(h1.target_pos, home, env.home_eef_pos), q_up,
                                          FUMBLE_REACH_STEPS // 2)}),
        Stage("back", {"h1": lambda: (home, q_up, FUMBLE_REACH_STEPS // 2)}),
        Stage("return", {"h2": lambda: (rest2, q2_up, 10)}),
    ]
    script = box["script"] = HumanScript("drop", stages, block=i, tail_from="return")
    script.fumble = info
    return script
