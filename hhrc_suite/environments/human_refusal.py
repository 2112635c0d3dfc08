"""The act of a refusal: h1 offers the block at the pass point, h2 pushes it back, h1 returns it.

After the gripper has let go and gone home, h1 brings the block, palm up, to the pass point as for a
place (``PASS_POS``), and h2 comes over it palm down, turned to its faces, as if to take it. h2 comes
down onto it until its palm touches the block's top (``touch_down_stages``: < 1 mm a step at the
touch) but does not take it: no weld switches, the block stays held by h1. Pressing on it (0.5 mm,
the touch's ``TOUCH_PRESS``), h2 pushes it back toward h1's side: both hands move together
``PUSH_BACK`` from the pass point toward h1's hand-over pose (h1 giving way to h2's push), h2's palm
on the block all the way, with its contact force measured every control step (``script.refusal``).
Then h2 lifts its hand off and goes back to rest, high over the towers, while h1 lifts the block,
turns its hand over over its own side and puts it down on a free spot of the robot's area, as the
put-down of :func:`~hhrc_suite.environments.human_acts.put_down_script` does from its
``lower_own_side`` on (the game core's refusal: the block goes back to the robot's side).

To someone watching: the block goes to h2 and comes back, h2's hand sending it back, then h1 sets it
down where the robot will pick it again; before 2026-12-24's ninth session h1 put it down without
offering it, as for a drop.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.hand_grip import GRIP_AGAIN, grip_stages, insert_before
from hhrc_suite.environments.human_acts import (
    FLIP_Z,
    H2_RISE,
    H2_TURN_BIAS,
    LET_GO_WAIT,
    PASS_POS,
    PUT_DOWN_TAIL,
    TOUCH_REACH,
    TOWER_CLEAR,
    face_aligned_yaw,
    hesitation_stages,
    put_down_script,
    robot_let_go,
    rotation,
    touch_down_stages,
)
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS, H2_YAW, HANDOVER_POS, TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.hands import PALM_TOP_Z, palm_down_quat, yaw_quat

PUSH_BACK = 0.07  # m: h2 pushes the offered block this far back from the pass point toward h1's hand-over pose
PUSH_STEPS = 12  # control steps of the push (both hands the same min-jerk motion: h2's palm stays on the block)
H2_OFF = 0.08  # m: h2 lifts its hand this far off the block before it goes back to rest


def refusal_script(env, i: int, spot_xy, hesitate: bool = False) -> HumanScript:
    """h1 offers block ``i`` at the pass point; h2's palm comes down on it and pushes it back; h1 puts it
    down at ``spot_xy`` on the robot's side."""
    h1, h2, name = env.h1, env.h2, env.blocks[i].name
    q1_up = yaw_quat(H1_YAW)
    pose = {"q2_down": palm_down_quat(H2_YAW)}
    rest2 = np.array(H2_REST_POS, float)
    home = np.array(HANDOVER_POS, float)
    back = home - PASS_POS
    push = PUSH_BACK * back / np.linalg.norm(back)
    grip_gap = BLOCK_HALF_SIZE + PALM_TOP_Z - TOUCH_REACH  # h2's origin over the block's center at the touch
    info = {"push_force_n": [], "push_gap_m": [], "touched": False}

    def above_block(h, steps):
        return lambda: (env.scene.block_pos(i) + np.array([0, 0, grip_gap + h]), pose["q2_down"], steps)

    def h2_over_offer():  # as for a take (place_script's to_pass): turned to the block's faces, 6 cm over it
        pose["q2_down"] = palm_down_quat(face_aligned_yaw(env.scene.block_xmat(i), H2_YAW + H2_TURN_BIAS))
        c = PASS_POS + rotation(q1_up) @ h1.hold_offset(name)
        return (c + np.array([0, 0, grip_gap + 0.06]), pose["q2_down"], 16)

    def touched():
        info["touched"] = bool(env.palm_touches("h2", i))

    # every control step of the push: h2's palm on the block (gap, force); the stage ends with the motions
    def pushing():
        gap, force = env.hand_touch("h2", i)
        info["push_gap_m"].append(float(gap))
        info["push_force_n"].append(float(force))
        return h1.done and h2.done

    def h2_up():
        top = TABLE_TOP_Z + 2 * BLOCK_HALF_SIZE * env.tallest_part() + TOWER_CLEAR
        p = h2.target_pos + np.array([0, 0, H2_OFF])
        return np.array([p[0], p[1], max(p[2], top)]), pose["q2_down"], 8

    def h2_away():  # over its rest spot at that height (over the towers), still palm down
        p = h2.target_pos
        return np.array([rest2[0], rest2[1], max(p[2], rest2[2] + H2_RISE)]), pose["q2_down"], 12

    high = np.array([home[0], home[1], FLIP_Z])
    let_go = robot_let_go(env, i)
    stages = [
        Stage("robot_lets_go", until=lambda: let_go() and env.arm_at_home(), min_wait=3, max_wait=LET_GO_WAIT),
        # h1 offers the block at the pass point; h2 comes over it as if to take it
        Stage("offer", {"h1": lambda: (PASS_POS, q1_up, 16), "h2": h2_over_offer}),
        *touch_down_stages(env, "h2", i, above_block),
        Stage("h2_declines", then=touched, min_wait=1),
        # h2 pushes it back: both hands the same motion, h2's palm pressing on the block's top (no weld)
        Stage("pushes_back", {"h1": lambda: (h1.target_pos + push, q1_up, PUSH_STEPS),
                              "h2": lambda: (h2.target_pos + push, pose["q2_down"], PUSH_STEPS)},
              until=pushing, stop_early=(0.0, 0.0, 0.0), paced=False),
        # h2 lifts off the block (h1 rises with it over its own side) ...
        Stage("h2_lets_it_be", {"h2": h2_up, "h1": lambda: (high, q1_up, 10)}),
        # ... and goes back toward its rest, high, while h1 turns its hand over over its own side
        Stage("turn_over", {"h1": lambda: (high, palm_down_quat(H1_YAW), 14), "h2": h2_away}),
    ]
    # fingers that move close before it turns over
    stages = insert_before(stages, "turn_over", grip_stages(env, "h1", i, again=GRIP_AGAIN))
    if hesitate:
        stages[1:1] = hesitation_stages(env)
    # then as a put-down, from h1 lowering over its own side on (h2 turns palm up on its way to rest in the carry)
    down = put_down_script(env, i, spot_xy, drop=False, name="refuse").stages
    stages += down[[st.name for st in down].index("lower_own_side"):]
    script = HumanScript("refuse", stages, block=i, tail_from=PUT_DOWN_TAIL)
    script.refusal = info
    return script
