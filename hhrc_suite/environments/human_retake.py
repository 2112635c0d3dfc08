"""What a hand does when its take is refused: ``HHRCBuild.hand_takes`` switches no weld on without measured contact
and reports ``take_without_contact:<hand>:<block>``; the act then does not go on as if the hand held the block. A take
from the table whose grip timed out (``hand_grip.grip_held``: the fingers and thumb not both pressing; the mis-pass's
takes) is refused the same way, without a weld (nor a report); h2's pass take still welds on contact then.

The hand opens its fingers, rises off the block and comes down onto it again until its palm touches, closes and
takes it once more (``TAKE_TRIES`` takes in all): the act then goes on where it was. Refused again, it gives up, and
the block stays where it lies (or, in h1's palm at the pass point, h1 puts it down in front of itself, out of the
robot's reach): it goes back to the robot's side as the game says, and out of the robot's reach it ends a Build-v0
episode by the game's rule for a block out of play (``BuildEnv._cut_short``: truncated, charged
``tasks.truncation``). A take that succeeds changes nothing: the act's stages are those it had.

- h2 taking the block from h1's palm at the pass point (``human_acts.place_script``): given up, h2 opens, rises over
  the towers and goes back toward its rest, reports ``placed_off_slot:<block>`` (the block did not reach its part's
  place), and h1 puts the block down at ``human_mispass.BACK_SPOT`` (the put-down of ``put_down_script`` from its
  ``lift`` on);
- h2 or h1 taking it from the table in a mis-pass (``human_mispass.mispass_script``): given up, the hand opens, rises
  and goes back (h2 to its rest, h1 over its own side and home), the block where it lies.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.hand_grip import grip_stages, open_stages
from hhrc_suite.environments.human_acts import (
    FLIP_Z,
    H2_RISE,
    PUT_DOWN_TAIL,
    TOWER_CLEAR,
    put_down_script,
    touch_down_stages,
)
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS, H2_YAW, HANDOVER_POS, TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.hands import palm_down_quat, yaw_quat

TAKE_TRIES = 2  # a hand takes a block at most this often (a refused take: it reaches onto it again once)
GIVE_UP_RISE = 0.08  # m: a hand that gives up rises this far off the block before it goes back
RETAKE_RISE = 0.06  # m: a hand that reaches for a block on the table again rises this far off it first


def refused_takes(script: HumanScript, hand: str) -> int:
    """Counts (and returns) the takes of ``hand`` refused in ``script`` so far, this one included."""
    counts = script.__dict__.setdefault("refused_takes", {})
    counts[hand] = counts.get(hand, 0) + 1
    return counts[hand]


def insert_next(script: HumanScript, extra: list[Stage]) -> None:
    """``extra`` runs right after the script's current stage, then the stages it had; its tail stays the same stage."""
    k = script.stage_index + 1
    tail = script.stages[script.tail_from].name if script.tail_from is not None and script.tail_from >= k else None
    script.stages[k:k] = extra
    if tail is not None:
        script.tail_from = [s.name for s in script.stages].index(tail, k + len(extra))
    script.budget += sum(s.budget() for s in extra)


def end_with(script: HumanScript, rest: list[Stage], tail: str | None) -> None:
    """The script's stages after its current one become ``rest`` (its tail from the one named ``tail``, if any)."""
    k = script.stage_index + 1
    script.stages[k:] = rest
    script.tail_from = [s.name for s in script.stages].index(tail, k) if tail is not None else None
    script.budget += sum(s.budget() for s in rest)


def retake_stages(env, hand: str, i: int, above, take_stage: Stage, light: bool = False, rise=None) -> list[Stage]:
    """``hand`` opens, comes down onto block ``i`` again until its palm touches (``touch_down_stages``: first up to
    ``TOUCH_NEAR`` over it), closes its fingers and takes it (``take_stage``, the act's own). ``rise``: its palm-down
    quat now; it first rises ``RETAKE_RISE`` at it and comes over the block from there (``above(RETAKE_RISE, 14)``: the
    reach may turn to another yaw, as the put-back's does, ``human_fumble.retry_stages``)."""
    drv, up = env.scene.drivers[hand], []
    if rise is not None:
        up = [Stage(f"{hand}_up", {hand: lambda: (drv.target_pos + np.array([0, 0, RETAKE_RISE]), rise(), 6)}),
              Stage(f"{hand}_over_again", {hand: above(RETAKE_RISE, 14)})]
    return [*open_stages(env, hand, i), *up, *touch_down_stages(env, hand, i, above),
            *grip_stages(env, hand, i, light=light), take_stage]


def h2_up_and_away(env, i: int, quat) -> list[Stage]:
    """h2, palm down at ``quat`` on block ``i``, opens, lifts its hand off (over the towers) and goes over its rest."""
    h2, rest2 = env.h2, np.array(H2_REST_POS, float)

    def up():
        top = TABLE_TOP_Z + 2 * BLOCK_HALF_SIZE * env.tallest_part() + TOWER_CLEAR
        p = h2.target_pos + np.array([0, 0, GIVE_UP_RISE])
        return np.array([p[0], p[1], max(p[2], top)]), quat(), 8

    def away():
        p = h2.target_pos
        return np.array([rest2[0], rest2[1], max(p[2], rest2[2] + H2_RISE)]), quat(), 12

    return [*open_stages(env, "h2", i), Stage("h2_gives_up", {"h2": up}), Stage("h2_away", {"h2": away})]


def pass_take_refused(env, script: HumanScript, i: int, pose: dict, above, take) -> None:
    """h2's take at the pass point (``place_script``'s ``take``) was refused: h2 reaches onto the block again and
    takes it, or (refused ``TAKE_TRIES`` times) gives up and h1 puts the block down in front of itself."""
    assert script is not None and script.block == i, "a take's fallback changes its own act's stages"
    if refused_takes(script, "h2") < TAKE_TRIES:
        insert_next(script, retake_stages(env, "h2", i, above, Stage("take", then=take, min_wait=1), light=True))
        return
    from hhrc_suite.environments.human_mispass import BACK_SPOT  # (it imports this module)

    env.report_failure(f"placed_off_slot:{env.blocks[i].name}")
    down = put_down_script(env, i, BACK_SPOT, drop=False, name="place").stages
    end_with(script, h2_up_and_away(env, i, lambda: pose["q2_down"]) + down[[s.name for s in down].index("lift"):],
             PUT_DOWN_TAIL)


def table_take_refused(env, script: HumanScript, hand: str, i: int, quat, above, take_stage: Stage) -> None:
    """A take of block ``i`` from the table by ``hand`` (palm down at ``quat()``) was refused (or its grip timed out):
    it rises, reaches onto the block again (``above`` may turn it to another yaw) and takes it, or (refused
    ``TAKE_TRIES`` times) leaves it there, on the robot's side, and goes back."""
    if refused_takes(script, hand) < TAKE_TRIES:
        insert_next(script, retake_stages(env, hand, i, above, take_stage, rise=quat))
        return
    env.block_state[i] = ROBOT_SIDE
    h1 = env.h1
    home, rest2 = np.array(HANDOVER_POS, float), np.array(H2_REST_POS, float)
    high = np.array([home[0], home[1], FLIP_Z])
    if hand == "h2":
        rest = h2_up_and_away(env, i, quat) + [
            Stage("h2_rest", {"h2": lambda: (rest2, yaw_quat(H2_YAW), 14), "h1": lambda: (high, yaw_quat(H1_YAW), 12)}),
            Stage("h1_home", {"h1": lambda: (home, yaw_quat(H1_YAW), 8)})]
        end_with(script, rest, "h2_rest")
        return
    q_down = palm_down_quat(H1_YAW)
    rest = [*open_stages(env, "h1", i),
            Stage("h1_gives_up", {"h1": lambda: (h1.target_pos + np.array([0, 0, GIVE_UP_RISE]), quat(), 8)}),
            Stage("h1_back", {"h1": lambda: (high, q_down, 14)}),
            Stage("h1_turn_up", {"h1": lambda: (high, yaw_quat(H1_YAW), 12)}),
            Stage("h1_home", {"h1": lambda: (home, yaw_quat(H1_YAW), 8)})]
    end_with(script, rest, "h1_turn_up")
