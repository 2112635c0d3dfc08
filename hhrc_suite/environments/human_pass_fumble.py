"""The act of a drop at the pass point (``HHRC_FUMBLE_AT=pass``): the block slips from h1's hand where h2 would take it.

After the gripper has let go and gone home, h1 carries the block palm up to the pass point as for a place
(``PASS_POS``, :func:`~hhrc_suite.environments.human_acts.place_script`'s ``to_pass``), while h2 lifts its
waiting hand out of the way (``H2_MAKE_WAY``: it does not come to take it). There its hold weld lets go and it
turns its palm over toward its little finger (``FUMBLE_ROLL``, as the fumble beside a spot): the block, held by
friction only, slides off the palm's edge and falls onto the table where physics takes it, its bottom ~20 cm
over the table when it leaves (a landing runs at the fine flight substeps of ``models.scene``: from there the
deepest contact of 20 drop episodes was 1.65 mm, so h1 does not lower its hand first). No weld and no script
places it: it comes to rest ~15 cm from the pass point toward h1's hand-over pose, out of h2's way. Once it lies
still, it is out of the robot's reach (the pass point is at x 0.17, the robot reaches x <= 0.06), so h1 picks it up
from where it lies and puts it back on a free spot of the robot's side (``human_fumble.put_back_stages``: palm down,
turned to its faces, it takes the block only with fingers and thumb around it, else it reaches again at another yaw
or leaves it, ``put_back_no_grip:<block>``): the game's consequence of a drop, the block back on the robot's side. A
block that came to rest upright in the robot's reach (it never did) is left there and h1 goes home.

Instead of going back palm up to its hand-over pose and turning over there (the put-back's ``pb_high`` and
``pb_turn_over``, 24 control steps), h1 turns on over from its side-turned hand to palm down, rising to
``FLIP_Z`` over the pass point (nothing lies under it but the fallen block, ~15 cm below).
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.human_acts import FLIP_Z, LET_GO_WAIT, PASS_POS, PUT_DOWN_TAIL, robot_let_go
from hhrc_suite.environments.human_fumble import (
    FUMBLE_ROLL_STEPS,
    FUMBLE_SETTLE,
    FUMBLE_SLIP_WAIT,
    H2_MAKE_WAY,
    continue_with,
    must_put_back,
    put_back_stages,
    rolled_quat,
)
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS, H2_YAW, HANDOVER_POS, TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.hands import palm_down_quat, yaw_quat

PASS_STEPS = 16  # control steps from the hand-over pose to the pass point (before HUMAN_PACE), as place_script's
# control steps of the turn on (90 deg) to palm down, rising to FLIP_Z (before HUMAN_PACE; pb_turn_over turns 180 deg
# in 14)
PASS_TURN_OVER_STEPS = 8


def slipped_check(env, i: int, box: dict, info: dict):
    """The check once the slipped block ``i`` is still (``box["script"]``: the drop's script): off the table, a
    failure; out of the robot's reach or not upright, h1 turns on to palm down over the pass point, picks it up
    and puts it back (``put_back_stages`` from its reach on replace the rest of the script)."""
    def check():
        info["landed"] = env.scene.block_pos(i).copy()
        if must_put_back(env, i):
            info["put_back"] = True

            def turn_on():  # from its side-turned hand on to palm down, rising over the pass point
                t = env.h1.target_pos
                return np.array([t[0], t[1], max(t[2], FLIP_Z)]), palm_down_quat(H1_YAW), PASS_TURN_OVER_STEPS

            stages = put_back_stages(env, i, info, box)
            start = [s.name for s in stages].index("pb_over")
            continue_with(box["script"], [Stage("pb_turns_on", {"h1": turn_on})] + stages[start:], PUT_DOWN_TAIL)
    return check


def pass_fumble_script(env, i: int) -> HumanScript:
    """Block ``i`` (in h1's palm) slips off h1's turning palm at the pass point and falls to the table."""
    h1, name = env.h1, env.blocks[i].name
    q_up, q_turn = yaw_quat(H1_YAW), rolled_quat()
    q2_up, rest2 = yaw_quat(H2_YAW), np.array(H2_REST_POS, float)
    home = np.array(HANDOVER_POS, float)
    at = np.array(PASS_POS, float)
    info = {"spot": None, "origin": at, "put_back": False, "fallback": False, "at": "pass"}
    box: dict = {}

    def on_table():  # the block's center less than 1 cm over a block lying on the table
        return env.scene.block_pos(i)[2] < TABLE_TOP_Z + BLOCK_HALF_SIZE + 0.01

    def let_go():  # the weld lets go: the block lies in the open palm, held by friction only
        h1.release(name)
        env.block_state[i] = ROBOT_SIDE
        info["let_go_pos"] = env.scene.block_pos(i).copy()

    let_go_and_home = robot_let_go(env, i)
    stages = [
        Stage("robot_lets_go", until=lambda: let_go_and_home() and env.arm_at_home(), min_wait=3, max_wait=LET_GO_WAIT),
        # palm up to the pass point, as for a place; h2 lifts its waiting hand out of the way (it will not take it)
        Stage("to_pass", {"h1": lambda: (at, q_up, PASS_STEPS), "h2": lambda: (rest2 + H2_MAKE_WAY, q2_up, PASS_STEPS)},
              then=let_go),
        # it turns its palm over toward its little finger: the block slides off the palm's edge and falls
        Stage("turn", {"h1": lambda: (at, q_turn, FUMBLE_ROLL_STEPS)}),
        Stage("slips", until=lambda: not env.hand_touches("h1", i) and on_table(), max_wait=FUMBLE_SLIP_WAIT),
        Stage("lands", until=lambda: not env.hand_touches("h1", i) and env.blocks_speed() < 0.02, min_wait=2,
              max_wait=FUMBLE_SETTLE, then=slipped_check(env, i, box, info)),
        # (left where it lies, in the robot's reach and upright) palm up again and back to its hand-over pose
        Stage("turn_back", {"h1": lambda: (h1.target_pos, q_up, 8)}),
        Stage("back", {"h1": lambda: (home, q_up, PASS_STEPS)}),
        Stage("return", {"h2": lambda: (rest2, q2_up, 10)}),
    ]
    script = box["script"] = HumanScript("drop", stages, block=i, tail_from="return")
    script.fumble = info
    return script
