"""A take refused for want of contact (``HHRCBuild.hand_takes`` returns False and reports
``take_without_contact:<hand>:<block>``) is honoured by every act that takes (``human_retake``): the hand reaches onto
the block again and takes it, or gives up and the block is never carried as held; a block so left out of the robot's
reach ends a Build-v0 episode by the game's rule for a block out of play (truncated, charged). The refusal is forced
by the contact reading: ``HHRCBuild.hand_touch`` of the taking hand reads a 1 cm gap during its take stage only (the
reach onto the block, which stops on ``palm_touches``, is the real one). Before, every caller but h1's put-back went on
as if the hand held the block: h2 "carried" nothing to its tower and the block was counted placed, or the mis-pass's
hands mimed the hand-back while the block lay where it was."""

import gymnasium as gym
import numpy as np
import pytest

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments import human_retake
from hhrc_suite.environments.block_state import IN_H1, PLACED_STATE, ROBOT_SIDE
from hhrc_suite.environments.build_physics import HHRCBuild
from hhrc_suite.environments.human_mispass import BACK_SPOT, MISPASS_SPOT
from hhrc_suite.tasks.spec import COLOR_INDEX, H1Profile, Need, Subgoal, TaskSpec

GAP = 0.01  # m: what the forced contact reading says


def task(**h1) -> TaskSpec:
    """3 red blocks, one sub-goal of 2 red (not finished by the first block): the first handover is the mistake
    asked for (or a place)."""
    return TaskSpec("takes", {"red": 3}, (Subgoal("one", (Need(("red",), 2),)),), ("one",), 8, H1Profile(0.0, 0.0, **h1))


def refuse(monkeypatch, hand: str, stage: str, times: int = 10**6) -> dict:
    """``hand``'s contact reading says a ``GAP`` while the running script is at ``stage`` (``times`` readings at most)."""
    real, seen = HHRCBuild.hand_touch, {"refused": 0}

    def hand_touch(self, h, i):
        sc = self.script
        if h == hand and sc is not None and sc.stage_name == stage and seen["refused"] < times:
            seen["refused"] += 1
            return GAP, 0.0
        return real(self, h, i)

    monkeypatch.setattr(HHRCBuild, "hand_touch", hand_touch)
    return seen


def play(env, color="red"):
    """One step of Build-v0; the stage names the humans' scripts ran (in order, each once per run) and, per control
    step, which block each hand held."""
    seen, held = [], []

    def hook(s):
        sc = s.script
        st = sc.stage_name if sc is not None else None
        if st is not None and (not seen or seen[-1] != st):
            seen.append(st)
        held.append((s.h1.holding, s.h2.holding))
    env.unwrapped.on_control_step = hook
    out = env.step(COLOR_INDEX[color])
    return out, seen, held


def block_of(e, info) -> tuple[int, str]:
    """The index and name of the block the step's primitive handed over."""
    i = info["physics"]["primitives"]["block"]["index"]
    return i, e.blocks[i].name


def assert_gave_up(e, step, names, refused: int, hand: str, stage: str, spot) -> None:
    """What every take refused ``TAKE_TRIES`` times ends in: ``hand`` ran its take ``stage`` twice, then gave up;
    both refusals reported; no hand holds the block, which lies at ``spot`` on the robot's side out of its reach;
    the episode truncated by the rule for a block out of play, and charged; no deep contact, no safety event."""
    o, r, term, trunc, info = step
    i, name = block_of(e, info)
    assert refused == human_retake.TAKE_TRIES == 2
    assert names.count(stage) == 2 and f"{hand}_gives_up" in names, names
    assert e.physical_failures.count(f"take_without_contact:{hand}:{name}") == 2
    assert e.h1.holding is None and e.h2.holding is None and e.block_state[i] == ROBOT_SIDE
    p = e.scene.block_pos(i)
    assert np.linalg.norm(p[:2] - np.array(spot)) < 0.03 and not e.in_reach(p)
    assert trunc and not term and info["physical_failure"] == f"block_out_of_reach:{name}"
    assert info["truncation_charge"] < 0
    assert max(e.penetrations) <= 0.003 and not e.safety_events


def test_h2_refused_twice_at_the_pass_gives_up_and_h1_puts_the_block_down_out_of_reach(monkeypatch):
    """h2's take at the pass point refused every time: h2 reaches onto the block again once, then gives up and goes
    back; h2 never holds the block and never sets it down (before: h1 let go, h2 went on to its tower with nothing,
    and the block was counted placed). h1, still holding it, puts it down in front of itself (out of the robot's
    reach): the episode is truncated by the game's rule for a block out of play, and charged."""
    seen_refused = refuse(monkeypatch, "h2", "take")
    env = gym.make("hhrc/Build-v0", task=task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        step, names, held = play(env)
        assert_gave_up(e, step, names, seen_refused["refused"], hand="h2", stage="take", spot=BACK_SPOT)
        info = step[4]
        _, name = block_of(e, info)
        assert info["outcome"] == "placed" and "set_down" not in names, names
        assert names.index("take") < names.index("h2_near", names.index("take")) < names.index("h2_gives_up")
        assert all(h2 is None for _, h2 in held)
        assert [(t["from"], t["to"]) for t in e.transfers] == [("robot", "h1")]
        assert f"placed_off_slot:{name}" in e.physical_failures
        assert e.subgoals_built() == [0]
    finally:
        env.close()


def test_h2_refused_once_at_the_pass_reaches_again_and_places_the_block(monkeypatch):
    """One refused take: h2 opens, comes down onto the block again, closes and takes it, and the place goes on as
    before (before: the act went on without a holder and the block never reached its tower)."""
    seen_refused = refuse(monkeypatch, "h2", "take", times=1)
    env = gym.make("hhrc/Build-v0", task=task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        (o, r, term, trunc, info), names, held = play(env)
        i, name = block_of(e, info)
        assert info["outcome"] == "placed" and seen_refused["refused"] == 1
        assert names.count("take") == 2 and "set_down" in names and "h2_gives_up" not in names, names
        assert [(t["from"], t["to"]) for t in e.transfers] == [("robot", "h1"), ("h1", "h2")]
        assert all(t["gap_m"] <= 0.0 for t in e.transfers)
        assert e.physical_failures == [f"take_without_contact:h2:{name}"]
        assert e.block_state[i] == PLACED_STATE and e.subgoals_built() == [1] and not trunc
    finally:
        env.close()


@pytest.mark.parametrize("hand", ["h2", "h1"])
def test_a_mispass_take_refused_twice_leaves_the_block_where_it_lies(monkeypatch, hand):
    """A mis-pass whose take from the table by ``hand`` is refused every time: the hand reaches again once, then
    leaves the block on the table where it lies (h2: at the wrong place; h1: where h2 set it down), holding nothing,
    and goes back; the block is on the robot's side out of its reach, and the episode is truncated and charged.
    Before: the hands went on as if they held it (h2 mimed the hand-back; h1 then took it from the wrong place)."""
    seen_refused = refuse(monkeypatch, hand, f"{hand}_takes")
    env = gym.make("hhrc/Build-v0", task=task(mispass=0.999))
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        step, names, held = play(env)
        spot = MISPASS_SPOT if hand == "h2" else BACK_SPOT
        assert_gave_up(e, step, names, seen_refused["refused"], hand=hand, stage=f"{hand}_takes", spot=spot)
        assert step[4]["outcome"] == "mispassed"
        moves = [(t["from"], t["to"]) for t in e.transfers]
        assert moves == ([("robot", "h1")] if hand == "h2" else [("robot", "h1"), ("table", "h2")])
        grabs = [sum(1 for a, b in zip(held, held[1:]) if a[k] is None and b[k] is not None) for k in (0, 1)]
        assert grabs == ([1, 0] if hand == "h2" else [1, 1])  # (h1 from the robot; h2 from the table)
        assert "let_go" not in names  # (the put-back's let-go: nothing is put back)
    finally:
        env.close()


def test_a_refused_take_of_a_block_left_in_h1s_palm_starts_no_return(monkeypatch):
    """``start_return`` (a block left lying in h1's palm, no handover counted) with h1's take refused: no script, the
    block stays on the robot's side, the refusal reported (before: h1 'put back' a block it did not hold)."""
    monkeypatch.setattr(HHRCBuild, "hand_touch", lambda self, h, i: (GAP, 0.0))
    env = gym.make("hhrc/Build-v0", task=task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        e.start_return(0)
        assert e.script is None and e.block_state[0] == ROBOT_SIDE != IN_H1 and e.h1.holding is None
        assert e.physical_failures == [f"take_without_contact:h1:{e.blocks[0].name}"]
    finally:
        env.close()
