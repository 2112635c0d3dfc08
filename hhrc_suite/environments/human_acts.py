"""What the hands of ``HHRCBuild`` do for each outcome the game core decides.

- PLACED: h1 carries the block to the pass point; h2 comes palm-down from above, turned to the
  block's faces, until its palm touches the block, takes it (``env.hand_takes``: weld on, gap and
  force logged), then h1 lets go; h2 lifts it, turns its hand palm up (the block swings up onto its
  palm: ``H2_PALM_UP``), carries it over the towers, turns palm down again and sets it on top of the tower of
  its sub-goal (``env.reserve_part_place``: one tower per sub-goal, at the place of its rank in
  h2's order);
- REFUSED: h1 offers the block at the pass point, h2 pushes it back (:mod:`~hhrc_suite.environments.human_refusal`),
  then h1 turns its hand over (over its own side, high) and sets the block down on a free spot
  of the robot's area, crossing it palm down under the gripper waiting at home;
- DROPPED: the same, but h1 lets go from ``DROP_HEIGHT``: the block falls and lies where it lands
  (the robot picks it from there), when ``FUMBLE`` is off; by default a fumble instead
  (:mod:`~hhrc_suite.environments.human_fumble`: the block slips off h1's turned palm);
- MISPASSED: h1 sets the block at the wrong place, h2 hands it back to h1, h1 puts it back on the
  robot's side (:mod:`~hhrc_suite.environments.human_mispass`);
- a hesitation (``event.hesitated``, then PLACED or REFUSED): h1 first holds the block back, drawn
  in toward itself, for ``HESITATE_HOLD`` control steps.

Every act first waits for the gripper to let go and leave h1's space (``robot_let_go``), and for the
arm to be home before a hand moves into the space it passed through. A hand reaching onto a block stops
when its palm touches it (``stop_early``: no pressing on to a target inside the block). Each act
is a :class:`~hhrc_suite.environments.human_scripts.HumanScript` over the env's public interface
(hands, blocks, ``block_state``, ``hand_takes``, ``report_failure``).
"""

from __future__ import annotations

import os

import numpy as np
from robosuite.utils.transform_utils import convert_quat, quat2mat

from hhrc_suite.environments.block_state import IN_H2, PLACED_STATE, ROBOT_SIDE
from hhrc_suite.environments.grasp_room import face_axis
from hhrc_suite.environments.hand_grip import (
    GRIP_AGAIN, fingers_let_go_height, grip_stages, insert_before, open_stages, reach_touched,
)
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS, H2_YAW, HANDOVER_POS, TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.hands import PALM_TOP_Z, palm_down_quat, quat_mul, yaw_quat
from hhrc_suite.tasks.game import DROPPED, MISPASSED, PLACED, REFUSED

PASS_POS = np.array([0.17, -0.02, 0.99])  # h1's palm center where h2 takes the block
DROP_HEIGHT = 0.025  # m, block bottom above the table when h1 lets go of a dropped block
CARRY_HEIGHT = 0.07  # m, block bottom above the table while carried to a spot
FLIP_Z = TABLE_TOP_Z + 0.20  # m, h1's hand origin at least this high while it turns palm up over the blocks
ROBOT_CLEAR = 0.15  # m, every robot geom's center this far from h1's palm before the humans move
TOUCH_REACH = 0.003  # m: a hand reaching down onto a block aims this far into its top ...
TOUCH_PRESS = (0.0, 0.0, -0.0005)  # ... and stops once it touches, pressing on this little
TOUCH_NEAR = 0.01 + TOUCH_REACH  # m: it comes fast to 1 cm over the block's top ...
TOUCH_STEPS = 16  # ... and takes this many control steps from there down (< 1 mm a step at the touch)
PUT_DOWN_TAIL = "up_own_side"  # a put-down's stages from this one on are its tail (the robot goes on meanwhile)
# a drop is a fumble (human_fumble.py: the block slips off h1's turned palm onto a free spot); HHRC_FUMBLE=0:
# the low put-down of put_down_script(drop=True) instead (the drop before 2026-12-24's eighth session)
FUMBLE = os.environ.get("HHRC_FUMBLE", "1") != "0"
# a refusal is a hand-back (human_refusal.py: h1 offers the block at the pass point, h2 pushes it back, h1 puts it
# down); HHRC_HAND_BACK=0: h1 puts it down without offering it (the refusal before 2026-12-24's ninth session)
HAND_BACK = os.environ.get("HHRC_HAND_BACK", "1") != "0"
# h2 carries a block palm up, the block resting on its palm (it turns its hand over after taking it, and back
# over the place; 4,040 of 16,857 welded oracle steps palm down instead of 6,580). HHRC_H2_PALM_UP=0: palm down
# all the way (the default in the ninth session, when a tilted set-down read 43 mm deep: docs/physics.md, tenth).
H2_PALM_UP = os.environ.get("HHRC_H2_PALM_UP", "1") != "0"
H2_TURN_STEPS = 10  # control steps of each of h2's turns (before HUMAN_PACE)
H2_TURN_LIFT = 0.03  # m: h2 rises this far while it turns palm up over the pass point
FLIP_BACK = np.array([0.0, -1.0, 0.0, 0.0])  # 180 deg back about the hand's own x axis: palm down -> palm up
PITCH_DOWN = np.array([np.cos(np.deg2rad(6.0)), 0.0, np.sin(np.deg2rad(6.0)), 0.0])  # fingers 12 deg down
HESITATE_HOLD = 20  # control steps (1 s) h1 holds a block back when it hesitates
LET_GO_WAIT = 60  # control steps the humans wait at most for that (the arm goes home meanwhile)


H2_MAKE_WAY = np.array([0.0, 0.0, 0.10])  # m: h2's waiting hand this far up while h1 reaches over the robot's area
H2_RISE = 0.12  # m, h2 rises this far off a tower before it turns palm up and goes to rest
TOWER_CLEAR = 0.07  # m: h2's palm-down hand origin this far over the tallest tower (its fingertips reach ~4 cm below)
# the block comes at 45 deg to h2's rest yaw: h2 turns to h1's yaw (the other way its fingers cut 15 mm into h1's thumb)
H2_TURN_BIAS = np.deg2rad(-30.0)


def face_aligned_yaw(block_xmat, near: float) -> float:
    """The yaw of the upright block's faces (a multiple of 90 deg off its x axis) nearest ``near``:
    a palm-down hand at that yaw has the block square under its palm, fingers and thumb clear of its
    corners (at 45 deg the thumb cut 12 mm into the block)."""
    # a tumbled block's x axis is near vertical and gives no yaw (h2's wrist came down on a corner, 3.2 mm)
    x = face_axis(block_xmat)
    psi = float(np.arctan2(x[1], x[0]))
    k = np.round((near - psi) / (np.pi / 2))
    return psi + k * np.pi / 2


def rotation(quat) -> np.ndarray:
    return quat2mat(convert_quat(quat, to="xyzw"))


def hand_origin_for(env, hand: str, block: int, block_center, quat) -> np.ndarray:
    """Hand-frame origin that puts the held ``block``'s center at ``block_center`` with hand at ``quat``."""
    offset = env.scene.drivers[hand].hold_offset(env.blocks[block].name)
    return np.asarray(block_center, float) - rotation(quat) @ offset


def robot_let_go(env, i: int):
    """The gripper let go of block ``i`` and left h1's space (no human moves into the robot's way)."""
    return lambda: not env.robot_touches(i) and env.robot_distance(env.h1.palm_pos) > ROBOT_CLEAR


def touch_down_stages(env, hand: str, i: int, above) -> list[Stage]:
    """``hand`` fast to ``TOUCH_NEAR`` over block ``i``, then slowly onto it until its palm touches.
    ``above(dz, steps)`` is the hand's target ``dz`` over its grip height over the block."""
    return [Stage(f"{hand}_near", {hand: above(TOUCH_NEAR, 8)}),
            Stage(f"{hand}_reaches", {hand: above(0.0, TOUCH_STEPS)}, until=lambda: reach_touched(env, hand, i),
                  max_wait=6, stop_early=TOUCH_PRESS)]


def hesitation_stages(env) -> list[Stage]:
    """h1 holds the block back for a while (the core's extra step of a hesitation): it draws its hand
    in toward itself and a little up, and waits there, palm up, before it goes on."""
    h1 = env.h1
    back = np.array([-np.cos(H1_YAW), -np.sin(H1_YAW), 0.0]) * 0.05 + np.array([0.0, 0.0, 0.03])
    return [Stage("hesitate", {"h1": lambda: (h1.target_pos + back, yaw_quat(H1_YAW), 8)}, min_wait=HESITATE_HOLD)]


def put_down_script(env, i: int, spot_xy, drop: bool, name: str, hesitate: bool = False) -> HumanScript:
    """h1 sets block ``i`` down at ``spot_xy`` (or lets it fall from ``DROP_HEIGHT``). It turns its
    hand over and back up only over its own side, high (mid-turn its thumb and fingers reach ~8 cm
    below the hand: turning over the blocks swept them away, turning by the gripper's home hit it),
    and crosses the robot's area palm down at carry height, under the gripper waiting at home."""
    h1 = env.h1
    q_up, q_down = yaw_quat(H1_YAW), palm_down_quat(H1_YAW)
    q2_up, rest2 = yaw_quat(H2_YAW), np.array(H2_REST_POS, float)
    home = np.array(HANDOVER_POS, float)
    high = np.array([home[0], home[1], FLIP_Z])
    # where h1's fingers, thumb or forearm would reach a neighbour, it lets go over the neighbours' tops
    # (set down among them, they went 7-15 mm into them): a short drop
    bottom = max(DROP_HEIGHT if drop else 0.003, env.let_go_height(spot_xy, i), fingers_let_go_height(env, spot_xy, i))
    over = np.array([spot_xy[0], spot_xy[1], TABLE_TOP_Z + BLOCK_HALF_SIZE + max(CARRY_HEIGHT, bottom)])
    at = np.array([spot_xy[0], spot_xy[1], TABLE_TOP_Z + BLOCK_HALF_SIZE + bottom])

    def let_go():
        h1.release(env.blocks[i].name)
        env.block_state[i] = ROBOT_SIDE

    def settled_check():
        if env.scene.block_pos(i)[2] < TABLE_TOP_Z - 0.02:
            env.report_failure(f"block_off_table:{env.blocks[i].name}")

    def low_at_own_side():  # down to carry height over its own side (nothing lies there)
        o = hand_origin_for(env, "h1", i, over, q_down)
        return np.array([home[0], home[1], o[2]]), q_down, 10

    let_go_and_home = robot_let_go(env, i)
    stages = [
        # h1 rises from where the gripper just left: it waits until the arm is home (rising while the
        # gripper retreated above it, its hand hit the gripper's fingers: up to 45 N)
        Stage("robot_lets_go", until=lambda: let_go_and_home() and env.arm_at_home(), min_wait=3, max_wait=LET_GO_WAIT),
        Stage("lift", {"h1": lambda: (high, q_up, 10)}),
        Stage("turn_over", {"h1": lambda: (high, q_down, 14)}),
        Stage("lower_own_side", {"h1": low_at_own_side}, until=env.arm_at_home, max_wait=LET_GO_WAIT),
        # h2 lifts its waiting hand out of the way of h1's forearm, which rises toward the elbow
        # over the robot's area (reaching to the robot's left, it ran into h2's palm: 9 mm)
        Stage("carry", {"h1": lambda: (hand_origin_for(env, "h1", i, over, q_down), q_down, 16),
                        "h2": lambda: (rest2 + H2_MAKE_WAY, q2_up, 12)}),
    ]
    stages += [
        # a dropped block too is let go low: from 6 cm it went 6-8 mm into the table at dt 0.004
        Stage("lower", {"h1": lambda: (hand_origin_for(env, "h1", i, at, q_down), q_down, 8)}),
        Stage("let_go", then=let_go, min_wait=1),
        # back up to carry height, under the gripper at home (its fingertips, 3 cm below the palm, clear
        # the block it let go; 3 cm up, they pressed it into the table as the hand went back)
        Stage("rise", {"h1": lambda: (h1.target_pos + np.array([0, 0, CARRY_HEIGHT - bottom]), q_down, 6)}),
        Stage("back", {"h1": lambda: (np.array([home[0], home[1], h1.target_pos[2]]), q_down, 16)}),
        Stage("up_own_side", {"h1": lambda: (high, q_down, 8)}),
        Stage("turn_up", {"h1": lambda: (high, q_up, 12)}),
        Stage("return", {"h1": lambda: (home, q_up, 8), "h2": lambda: (rest2, q2_up, 8)},
              until=lambda: env.blocks_speed() < 0.02, max_wait=30, then=settled_check),
    ]
    # with fingers that move (hand_grip): h1 closes them on the block before it turns over (timed out: it opens and
    # closes again, ``GRIP_AGAIN``), opens them once it let go
    stages = insert_before(insert_before(stages, "turn_over", grip_stages(env, "h1", i, again=GRIP_AGAIN)), "rise",
                           open_stages(env, "h1", i))
    if hesitate:
        stages[1:1] = hesitation_stages(env)
    # from "up_own_side" on only h1 moves, over its own side (nothing lies there), back to its hand-over
    # pose: the robot goes for the next block meanwhile (a block near h1's fingers waits for it,
    # ``BuildEnv._h1_steps_back``; a hand-over is not detected while a script runs)
    return HumanScript(name, stages, block=i, tail_from=PUT_DOWN_TAIL)


def place_script(env, i: int, target, hesitate: bool = False) -> HumanScript:
    """h1 brings block ``i`` to the pass point; h2 takes it from above and sets it with its center
    at ``target`` (on the table or on top of its part's tower)."""
    h1, h2, name = env.h1, env.h2, env.blocks[i].name
    q1_up = yaw_quat(H1_YAW)
    q2_up = yaw_quat(H2_YAW)
    pose = {"q2_down": palm_down_quat(H2_YAW)}  # h2's palm-down grip, aligned with the block's faces at the pass
    home1, rest2 = np.array(HANDOVER_POS, float), np.array(H2_REST_POS, float)
    slot_pos = np.asarray(target, float)
    # h2's origin above the block center when it takes it: reaching 3 mm into the block top, stopped
    # (0.5 mm on) once its palm touches (a palm 3 mm above it took the block across a gap; aimed 0.5
    # mm into it without stopping, the palm pressed 3.1 mm deep; aimed 2 mm into it, 6 mm)
    grip_gap = BLOCK_HALF_SIZE + PALM_TOP_Z - TOUCH_REACH

    def above_block(h, steps):
        return lambda: (env.scene.block_pos(i) + np.array([0, 0, grip_gap + h]), pose["q2_down"], steps)

    def h2_over_pass():
        pose["q2_down"] = palm_down_quat(face_aligned_yaw(env.scene.block_xmat(i), H2_YAW + H2_TURN_BIAS))
        c = PASS_POS + rotation(q1_up) @ h1.hold_offset(name)
        return (c + np.array([0, 0, grip_gap + 0.06]), pose["q2_down"], 16)

    def take():  # h2 holds before h1 lets go: the block always has a holder touching it
        # refused (no contact): h2 reaches onto it again, or gives up. A timed-out grip still takes here, on measured
        # contact: refusing it made the IIWA's h2 set block4 2 cm off its slot (tests/test_arms.py, seed 4)
        if not env.hand_takes("h2", i, "h1"):
            from hhrc_suite.environments.human_retake import pass_take_refused  # (it builds on this module)

            return pass_take_refused(env, env.script, i, pose, above_block, take)
        h1.release(name)
        env.block_state[i] = IN_H2

    def set_down():
        h2.release(name)
        env.block_state[i] = PLACED_STATE

    def above_towers(p):  # h2's hand over every tower on its way to rest (its palm met a 4-block tower)
        top = TABLE_TOP_Z + 2 * BLOCK_HALF_SIZE * env.tallest_part()
        return np.array([p[0], p[1], max(p[2], top + TOWER_CLEAR)])

    def check():
        if not env.block_rests_at(i, slot_pos):
            env.report_failure(f"placed_off_slot:{name}")

    let_go = robot_let_go(env, i)
    # over the place high enough to clear every tower on the way, then down onto this one
    high = TABLE_TOP_Z + BLOCK_HALF_SIZE + 2 * BLOCK_HALF_SIZE * env.tallest_part() + CARRY_HEIGHT
    over_high = np.array([slot_pos[0], slot_pos[1], max(high, slot_pos[2] + CARRY_HEIGHT)])
    over = slot_pos + np.array([0, 0, CARRY_HEIGHT])
    at = slot_pos + np.array([0, 0, 0.002])
    stages = [
        # h2 reaches over the pass point only once the arm is home (reaching while the gripper was still
        # on its way, h2's fingers touched its finger, 18 N)
        Stage("robot_lets_go", until=lambda: let_go() and env.arm_at_home(), min_wait=3, max_wait=LET_GO_WAIT),
        Stage("to_pass", {"h1": lambda: (PASS_POS, q1_up, 16), "h2": h2_over_pass}),
        # down to 1 cm over the block, then slowly onto it (at 8 steps from 6 cm the palm came down
        # ~1 cm a control step at the touch and pressed in before the stop)
        *touch_down_stages(env, "h2", i, above_block),
        Stage("take", then=take, min_wait=1),
        *h2_carry_stages(env, i, pose, over_high),
        Stage("over_part", {"h2": lambda: (hand_origin_for(env, "h2", i, over, pose["q2_down"]), pose["q2_down"], 6)}),
        Stage("lower", {"h2": lambda: (hand_origin_for(env, "h2", i, at, pose["q2_down"]), pose["q2_down"], 10)}),
        Stage("set_down", then=set_down, min_wait=1),
        # well above the towers before turning palm up: mid-turn the fingers reach ~8 cm below the hand
        Stage("rise", {"h2": lambda: (above_towers(h2.target_pos + np.array([0, 0, H2_RISE])), pose["q2_down"], 8)},
              then=check),
        # over to its rest spot at that height, then palm up and down: turning and descending on the way,
        # its fingers knocked over the towers it passed (in place order, the earlier ones are on the way)
        Stage("away", {"h2": lambda: (np.array([rest2[0], rest2[1], h2.target_pos[2]]), pose["q2_down"], 12)}),
        Stage("rest", {"h2": lambda: (rest2, q2_up, 14)}),  # (h1 is home since h2_lifts; in the tail it may step back)
    ]
    # with fingers that move (hand_grip): h2 closes them on the block before it takes it, opens them once it set it down
    stages = insert_before(insert_before(stages, "take", grip_stages(env, "h2", i, light=True)), "rise",
                           open_stages(env, "h2", i))
    if hesitate:
        stages[1:1] = hesitation_stages(env)
    # from "away" on only h2 moves, over its own side, high: the robot goes for the next block meanwhile
    return HumanScript("place", stages, block=i, tail_from="away")


def h2_carry_stages(env, i: int, pose: dict, over_high) -> list[Stage]:
    """h2 carries block ``i`` from over the pass point to over its part's place, the block's center at
    ``over_high``, palm down (``pose["q2_down"]``) there. With ``H2_PALM_UP``: it turns its hand palm up
    first (about the hand's origin: the block swings up onto its palm, held there by its weight), carries it
    palm up, and turns palm down again over the place (the block swings down under the palm)."""
    h2 = env.h2
    q1_up, home1 = yaw_quat(H1_YAW), np.array(HANDOVER_POS, float)

    def lift():
        return h2.target_pos + np.array([0, 0, 0.06]), pose["q2_down"], 6

    if not H2_PALM_UP:  # h1 goes home as h2 lifts the block off its palm
        return [Stage("h2_lifts", {"h2": lift, "h1": lambda: (home1, q1_up, 16)}, paced=False),
                # at its full 16 steps: at HUMAN_PACE the block hung palm down lost touch with h2's palm (0.0 mm)
                # on the way
                Stage("carry", {"h2": lambda: (hand_origin_for(env, "h2", i, over_high, pose["q2_down"]),
                                               pose["q2_down"], 16)},
                      paced=False)]

    def q_up():  # palm up at the same yaw, fingers a little down (its forearm level): the block rests on its palm
        return quat_mul(quat_mul(pose["q2_down"], FLIP_BACK), PITCH_DOWN)

    # h2 lifts the block off h1's still palm, then turns palm up as h1 goes home (below it, away from it)
    return [Stage("h2_lifts", {"h2": lift}, paced=False),
            Stage("h2_turns_up", {"h2": lambda: (h2.target_pos + np.array([0, 0, H2_TURN_LIFT]), q_up(), H2_TURN_STEPS),
                                  "h1": lambda: (home1, q1_up, 16)}),
            # the hand's origin to where it turns palm down again over the place (the block then at over_high)
            Stage("carry", {"h2": lambda: (hand_origin_for(env, "h2", i, over_high, pose["q2_down"]), q_up(), 16)}),
            Stage("h2_turns_down", {"h2": lambda: (h2.target_pos, pose["q2_down"], H2_TURN_STEPS)})]


def return_script(env, i: int) -> HumanScript:
    """h1 puts back a block it got without a handover being counted (no game step)."""
    return put_down_script(env, i, env.free_spot(i), drop=False, name="return")


def act_out(env, i: int, event) -> HumanScript:
    """The script that acts out the game's ``event`` for block ``i`` (now in h1's hand)."""
    if event.outcome == PLACED:
        return place_script(env, i, env.reserve_part_place(event.subgoal, i), hesitate=event.hesitated)
    if event.outcome == REFUSED:
        if HAND_BACK:
            from hhrc_suite.environments.human_refusal import refusal_script  # (it builds on this module)

            return refusal_script(env, i, env.free_spot(i), hesitate=event.hesitated)
        return put_down_script(env, i, env.free_spot(i), drop=False, name="refuse", hesitate=event.hesitated)
    if event.outcome == DROPPED:
        if FUMBLE:
            from hhrc_suite.environments import human_fumble  # (it builds on this module)

            if human_fumble.FUMBLE_AT == "pass":  # HHRC_FUMBLE_AT=pass: at the pass point (human_pass_fumble.py)
                from hhrc_suite.environments.human_pass_fumble import pass_fumble_script

                return pass_fumble_script(env, i)
            return human_fumble.fumble_script(env, i)
        return put_down_script(env, i, env.free_spot(i), drop=True, name="drop")
    if event.outcome == MISPASSED:  # to the wrong place, handed back by h2, then to the robot's side
        from hhrc_suite.environments.human_mispass import mispass_script  # (it builds on this module)

        return mispass_script(env, i, env.free_spot(i))
    raise ValueError(f"event outcome {event.outcome_name!r}: nothing to act out")

