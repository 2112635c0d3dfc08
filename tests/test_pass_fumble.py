"""The drop at the pass point (``HHRC_FUMBLE_AT=pass``, human_pass_fumble.py): the block slips from h1's hand
where h2 would take it, falls freely to the table, and h1 puts it back on the robot's side."""

import gymnasium as gym
import numpy as np
import pytest

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments import human_acts, human_fumble
from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.human_acts import PASS_POS
from hhrc_suite.models.arenas import TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE, block_is_upright
from hhrc_suite.tasks.spec import COLOR_INDEX, H1Profile, Need, Subgoal, TaskSpec


def dropping_task() -> TaskSpec:
    """2 red blocks, one sub-goal; h1 drops (nearly) every block handed to it."""
    return TaskSpec("drops", {"red": 2}, (Subgoal("one", (Need(("red",), 1),)),), ("one",), 8, H1Profile(0.999, 0.999))


@pytest.fixture
def at_pass(monkeypatch):
    monkeypatch.setattr(human_acts, "FUMBLE", True)
    monkeypatch.setattr(human_fumble, "FUMBLE_AT", "pass")


def test_a_drop_slips_at_the_pass_point_falls_freely_and_is_put_back_upright(at_pass):
    """h1 carries the block to the pass point; there its weld lets go and the block leaves its hand (x > 0.1,
    out of the robot's reach), falls for some control steps held by no hand and touching nothing, lands on the
    table; h1 takes it from the table only in contact and it ends upright on the robot's side, in its reach.
    No contact deeper than 3 mm, no human-robot contact, no welded step without contact."""
    env = gym.make("hhrc/Build-v0", task=dropping_task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        seen = []

        def hook(s):
            sc = s.script
            if sc is None or sc.done or sc.block is None:
                return
            name = s.blocks[sc.block].name
            held = s.h1.is_holding(name) or s.h2.is_holding(name)
            seen.append((sc.stages[sc.stage_index].name, held, s.hand_touches("h1", sc.block),
                         s.scene.block_pos(sc.block).copy(), s.scene.blocks_in_flight()))
        env.unwrapped.on_control_step = hook
        o, r, term, trunc, info = env.step(COLOR_INDEX["red"])
        assert info["outcome"] == "dropped" and info["physical_failure"] is None, info["physics"]["failures"]
        i = info["physics"]["primitives"]["block"]["index"]
        fumble = e.script.fumble if e.script is not None else None
        # it left h1's hand at the pass point, out of the robot's reach
        first_free = next(k for k, (_, held, *_r) in enumerate(seen) if not held)
        p0 = seen[first_free - 1][3]
        assert p0[0] > 0.1 and np.linalg.norm(p0[:2] - PASS_POS[:2]) < 0.03, p0
        # it fell: control steps with no weld, no hand touching it, in flight, falling over 5 mm a step, x > 0.1
        falling = [k for k in range(first_free + 1, len(seen)) if not seen[k][1] and not seen[k][2] and seen[k][4] > 0
                   and seen[k - 1][3][2] - seen[k][3][2] > 0.005 and seen[k][3][0] > 0.1]
        assert len(falling) >= 2, [(s[0], s[1], s[2], np.round(s[3], 3), s[4]) for s in seen[first_free:first_free + 12]]
        stages = [s[0] for s in seen]
        assert "pb_takes" in stages and "to_pass" in stages and "h2_reaches" not in stages  # h2 never reached for it
        moves = [(t["from"], t["to"]) for t in e.transfers]
        assert moves == [("robot", "h1"), ("table", "h1")] and all(t["gap_m"] <= 0.0 for t in e.transfers)
        if fumble is not None:
            assert fumble.get("put_back") and fumble["landed"][0] > 0.06
        p = e.scene.block_pos(i)
        assert e.block_state[i] == ROBOT_SIDE and e.in_reach(p) and abs(p[2] - (TABLE_TOP_Z + BLOCK_HALF_SIZE)) < 0.002
        assert block_is_upright(e.scene.block_xmat(i))
        assert max(e.penetrations) <= 0.003 and not e.safety_events
        assert e.weld_log["no_contact"] == 0 and e.weld_log["palm_down_unpinched"] == 0
    finally:
        env.close()


def test_the_switch_is_recorded_by_physics_flags(monkeypatch):
    import os

    from hhrc_suite.environments.flags import physics_flags

    assert human_fumble.FUMBLE_AT == os.environ.get("HHRC_FUMBLE_AT", "pass")  # the default: at the pass point

    monkeypatch.setattr(human_fumble, "FUMBLE_AT", "pass")
    assert physics_flags()["FUMBLE_AT_PASS"] is True
    monkeypatch.setattr(human_fumble, "FUMBLE_AT", "spot")
    assert physics_flags()["FUMBLE_AT_PASS"] is False
