"""The act of a mis-pass: h1 sets the block where h2 did not want it, h2 hands it back.

h1 lifts the block over its own side, turns its hand over there (high, nothing below; the arm at
home) and sets the block on the table at ``MISPASS_SPOT``, between the two humans, away from h2's towers. h2 comes down
palm first onto it until its palm touches it, takes it (``env.hand_takes``, from the table) and sets
it down in front of h1 (``BACK_SPOT``); h1, palm down, takes it from there the same way and puts it
back on the robot's side as after a refusal (the carry of
:func:`~hhrc_suite.environments.human_acts.put_down_script`), as the core says (the block goes back
to the robot's side; 2 steps). No block goes from palm to palm: lowered by one hand onto the other's
palm, it was pressed 27-29 mm into it before the contact stopped the motion. A take refused for want of
contact (``hand_takes``): the hand reaches onto the block again, or leaves it where it lies
(:mod:`~hhrc_suite.environments.human_retake`).
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.block_state import IN_H1, IN_H2
from hhrc_suite.environments.hand_grip import GRIP_AGAIN, grip_held, grip_stages, grip_yaw, insert_before, open_stages
from hhrc_suite.environments.human_acts import (
    CARRY_HEIGHT,
    FLIP_Z,
    H2_TURN_BIAS,
    LET_GO_WAIT,
    PUT_DOWN_TAIL,
    TOUCH_REACH,
    face_aligned_yaw,
    hand_origin_for,
    put_down_script,
    robot_let_go,
    touch_down_stages,
)
from hhrc_suite.environments.human_fumble import put_back_yaws, untried_face_yaws
from hhrc_suite.environments.human_retake import table_take_refused
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.environments.layout import forearm_clearance
from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS, H2_YAW, HANDOVER_POS, TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.hands import PALM_TOP_Z, palm_down_quat, yaw_quat

MISPASS_SPOT = (0.22, -0.12)  # m (world xy): the wrong place, on the table between h1 and h2
BACK_SPOT = (0.13, -0.12)  # m: where h2 sets it back down, in front of h1
# a palm-down hand's origin over a block's center, reaching into its top
H2_TAKE_GAP = BLOCK_HALF_SIZE + PALM_TOP_Z - TOUCH_REACH
HANDS_CLEAR = 0.10  # m (xy): a hand reaching for a block on the table keeps its forearm this far from the other's palm


def mispass_script(env, i: int, spot_xy) -> HumanScript:
    """Block ``i`` (in h1's palm) goes to the wrong place; h2 takes it from there and sets it down in
    front of h1; h1, palm down, takes it from the table and puts it back at ``spot_xy`` (robot's side).
    Every change of holder is a palm coming down onto the block until it touches it."""
    h1, h2, name = env.h1, env.h2, env.blocks[i].name
    q1_up, q1_down = yaw_quat(H1_YAW), palm_down_quat(H1_YAW)
    q2_up = yaw_quat(H2_YAW)
    pose = {"q2": palm_down_quat(H2_YAW), "q1": q1_down}
    z_on_table = TABLE_TOP_Z + BLOCK_HALF_SIZE + 0.003
    own_high = np.array([HANDOVER_POS[0], HANDOVER_POS[1], FLIP_Z])
    wrong = np.array([MISPASS_SPOT[0], MISPASS_SPOT[1], z_on_table])
    back_at = np.array([BACK_SPOT[0], BACK_SPOT[1], z_on_table])
    rest2 = np.array(H2_REST_POS, float)
    box = {}  # the script, for a refused take to change its stages

    reach = {"h1": {"tried": []}, "h2": {"tried": []}}  # per hand: its reach's yaw and the yaws tried (reach_yaw)

    def over_block(hand, dz, steps):  # palm down over the block lying on the table, turned to its faces
        def move():
            pose["q2" if hand == "h2" else "q1"] = q = palm_down_quat(reach_yaw(env, hand, i, reach[hand]))
            return env.scene.block_pos(i) + np.array([0, 0, H2_TAKE_GAP + dz]), q, steps
        return move

    def carried(hand, center, steps):
        key = "q2" if hand == "h2" else "q1"
        return lambda: (hand_origin_for(env, hand, i, center, pose[key]), pose[key], steps)

    def set_on_table(hand, state):
        def act():
            env.scene.drivers[hand].release(name)
            env.block_state[i] = state
        return act

    def take_stage(hand):  # a refused take (no contact, or its grip timed out: no take then): the hand reaches onto
        def take():  # the block again, at a yaw not tried yet where there is one, or leaves it
            reach[hand]["tried"].append(reach[hand].pop("yaw"))  # (the next reach chooses again)
            if not (grip_held(env, hand) and env.hand_takes(hand, i, "table")):
                table_take_refused(env, box["script"], hand, i, lambda: pose["q2" if hand == "h2" else "q1"],
                                   lambda dz, steps: over_block(hand, dz, steps), take_stage(hand))
        return Stage(f"{hand}_takes", then=take, min_wait=1)

    def takes_from_table(hand):  # palm down over the block, onto it until it touches, and take it
        return [Stage(f"{hand}_over", {hand: over_block(hand, 0.06, 14)}),
                *touch_down_stages(env, hand, i, lambda dz, steps: over_block(hand, dz, steps)),
                *grip_stages(env, hand, i), take_stage(hand)]

    up = np.array([0, 0, CARRY_HEIGHT])
    let_go = robot_let_go(env, i)
    stages = [
        # h1 turns over high over its own side once the arm is home (turning at the pass point, its
        # fingers hit h2's waiting hand, which pressed the block 29 mm into h1's palm)
        Stage("robot_lets_go", until=lambda: let_go() and env.arm_at_home(), min_wait=3, max_wait=LET_GO_WAIT),
        Stage("lift", {"h1": lambda: (own_high, q1_up, 10)}),
        Stage("turn_over", {"h1": lambda: (own_high, q1_down, 14)}),
        Stage("carry", {"h1": carried("h1", wrong + up, 16)}),
        Stage("set_wrong", {"h1": carried("h1", wrong, 8)}),
        Stage("h1_lets_go", then=set_on_table("h1", IN_H2), min_wait=2),
        # one hand at a time over the block: h1 up and back over its own side, then h2 comes
        Stage("h1_rises", {"h1": lambda: (h1.target_pos + np.array([0, 0, 0.08]), q1_down, 8)}),
        # one hand after the other (h2 coming while h1 went back, their hands caught in each other)
        Stage("h1_back", {"h1": lambda: (own_high, q1_down, 12)}),
        *takes_from_table("h2"),
        Stage("h2_lifts", {"h2": lambda: (h2.target_pos + np.array([0, 0, 0.05]), pose["q2"], 6)}),
        Stage("h2_hands_back", {"h2": carried("h2", back_at + up, 10)}),
        Stage("h2_sets_down", {"h2": carried("h2", back_at, 8)}),
        Stage("h2_lets_go", then=set_on_table("h2", IN_H1), min_wait=2),
        Stage("h2_rises", {"h2": lambda: (h2.target_pos + np.array([0, 0, 0.10]), pose["q2"], 8)}),
        Stage("h2_rest", {"h2": lambda: (rest2, q2_up, 14)}),
        *takes_from_table("h1"),
        Stage("h1_lifts", {"h1": lambda: (h1.target_pos + np.array([0, 0, 0.05]), pose["q1"], 6)}),
    ]
    # with fingers that move (hand_grip): h1 closes them before it turns over, h2 opens them once it let go
    stages = insert_before(insert_before(stages, "turn_over", grip_stages(env, "h1", i, again=GRIP_AGAIN)), "h2_rises",
                           open_stages(env, "h2", i))
    stages = insert_before(stages, "h1_rises", open_stages(env, "h1", i))
    # then as a put-back, from its carry on: palm down over the spot, set down, back, palm up
    back = put_down_script(env, i, spot_xy, drop=False, name="mispass").stages
    stages += back[[st.name for st in back].index("carry"):]
    box["script"] = script = HumanScript("mispass", stages, block=i, tail_from=PUT_DOWN_TAIL)
    return script


def reach_yaw(env, hand: str, i: int, reach: dict) -> float:
    """The yaw of ``hand``'s reach for block ``i`` now: ``reach["yaw"]``, chosen once a reach (``mispass_yaw``, at its
    first motion; a take pops it into ``reach["tried"]``), so its hand does not turn on the way down."""
    if "yaw" not in reach:
        reach["yaw"] = mispass_yaw(env, hand, i, reach)
    return reach["yaw"]


def mispass_yaw(env, hand: str, i: int, reach: dict) -> float:
    """The palm-down yaw of ``hand``'s reach for block ``i`` lying on the table in a mis-pass: of its face-aligned
    yaws not tried yet (``reach["tried"]``) whose forearm keeps ``HANDS_CLEAR`` from the other hand's palm, the one
    whose fingers' and thumb's sweep has the fewest neighbours (``grip_yaw``), the nearest to the hand's own yaw of
    those. h1: of those whose forearm clears the gripper at home too (``human_fumble.put_back_yaws``, as its
    put-back); h2: about its turned yaw (``H2_YAW + H2_TURN_BIAS``: turned up to 45 deg toward +y, its forearm swept
    a block off its own tower). (At h1's own yaw alone, its open fingers came down on the neighbour: stopped 2.5-3.5
    mm over the block, the thumb alone touched it, task seed 8, episode 12; turned 90 deg toward h2 to reach again,
    h1's forearm went 3.3 mm into h2's.)"""
    near = H1_YAW if hand == "h1" else H2_YAW + H2_TURN_BIAS
    yaw = face_aligned_yaw(env.scene.block_xmat(i), near)
    yaws = put_back_yaws(env, i, reach) if hand == "h1" else untried_face_yaws(env, i, near, reach["tried"])
    other = env.scene.drivers["h2" if hand == "h1" else "h1"].palm_pos
    yaws = [y for y in yaws if forearm_clearance(env.scene.block_pos(i), other, y) >= HANDS_CLEAR]
    return grip_yaw(env, i, yaws or (yaw,), near)
