"""The rules and Eq. (1), against returns computed by hand."""

import numpy as np
import pytest

from hhrc_suite.tasks import COLOR_NAMES, DROPPED, PLACED, REFUSED, Game, H1Profile, IllegalActionError, TaskSpec, theoretical_max
from hhrc_suite.tasks.reward import step_reward
from hhrc_suite.tasks.spec import Need, Subgoal

C = {name: i for i, name in enumerate(COLOR_NAMES)}
TWO_TOWERS = TaskSpec(
    "two-towers",
    {"red": 3, "blue": 2, "green": 2, "yellow": 1},
    (
        Subgoal("base", (Need(("red",), 2),)),
        Subgoal("left", (Need(("blue", "green"), 2),)),
        Subgoal("top", (Need(("yellow", "red"), 1),)),
    ),
    ("base", "left", "top"),
    40,
)


def play(spec, profile, colors, uniform=0.5):
    game = Game(spec, profile, np.full(spec.horizon, uniform))
    rewards, events = [], []
    for name in colors:
        r, e = game.step(C[name])
        rewards.append(r)
        events.append(e)
    return game, rewards, events


def test_eq1_reward_definition():
    assert step_reward(5, 2, 3) == pytest.approx(-1.0)
    assert step_reward(1, 0, 1) == -1.0


def test_perfect_episode_equals_theoretical_max():
    game, rewards, events = play(TWO_TOWERS, H1Profile(0.0, 0.0), ["red", "red", "blue", "green", "yellow"])
    # base: t=1,2 -> -1, -2 ; left (k=2, i=2): -1/2, -2/2 ; top (k=4, i=3): -1/3
    assert rewards == pytest.approx([-1, -2, -0.5, -1, -1 / 3])
    assert sum(rewards) == pytest.approx(-(3 + 1.5 + 1 / 3))
    assert sum(rewards) == pytest.approx(theoretical_max(TWO_TOWERS))
    assert game.finished and all(e.outcome == PLACED for e in events)
    assert [e.build_slot for e in events] == [0, 1, 2, 3, 4]


def test_refusals_cost_time_and_put_the_block_back():
    game, rewards, events = play(
        TWO_TOWERS, H1Profile(0.0, 0.0), ["blue", "red", "red", "yellow", "blue", "green", "red"]
    )
    # blue refused (base wants red) t=1: -1; reds t=2,3: -2,-3 (k=3);
    # yellow refused by left t=4: -1/2; blue, green t=5,6: -1, -3/2 (k=6); red on top t=7: -1/3
    assert rewards == pytest.approx([-1, -2, -3, -0.5, -1, -1.5, -1 / 3])
    assert sum(rewards) == pytest.approx(-28 / 3)
    assert [e.outcome for e in events][:4] == [REFUSED, PLACED, PLACED, REFUSED]
    assert game.finished
    assert game.pool[C["yellow"]] == 1 and game.pool[C["red"]] == 0


def test_drops_on_color_switches_return_the_block():
    # h1 drops every switch (u = 0.5 < 0.6), never a repeat.
    game, rewards, events = play(
        TWO_TOWERS,
        H1Profile(0.0, 0.6),
        ["red", "red", "blue", "blue", "green", "blue", "blue", "yellow", "red", "red"],
    )
    outcomes = [e.outcome for e in events]
    assert outcomes == [PLACED, PLACED, DROPPED, PLACED, DROPPED, DROPPED, PLACED, DROPPED, DROPPED, PLACED]
    # base k=0: -1,-2 | left k=2, i=2: t=3..7 -> -1/2,-1,-3/2,-2,-5/2 | top k=7, i=3: t=8..10 -> -1/3,-2/3,-1
    assert rewards == pytest.approx([-1, -2, -0.5, -1, -1.5, -2, -2.5, -1 / 3, -2 / 3, -1])
    assert sum(rewards) == pytest.approx(-12.5)
    assert game.finished


def test_most_constrained_need_takes_the_block():
    spec = TaskSpec(
        "choice",
        {"red": 2, "blue": 1},
        (Subgoal("s", (Need(("red", "blue"), 1), Need(("red",), 1))),),
        ("s",),
        5,
    )
    _, _, events = play(spec, H1Profile(0.0, 0.0), ["red"])
    assert events[0].need == 1  # the red-only need, so blue can still fill the other


def test_non_generous_task_refuses_a_block_that_would_strand_the_structure():
    # One red: if it went to the red-or-blue need, the red-only need could never be met.
    spec = TaskSpec(
        "scarce",
        {"red": 1, "blue": 1},
        (Subgoal("a", (Need(("red", "blue"), 1),)), Subgoal("b", (Need(("red",), 1),))),
        ("a", "b"),
        6,
    )
    game, _, events = play(spec, H1Profile(0.0, 0.0), ["red", "blue", "red"])
    assert [e.outcome for e in events] == [REFUSED, PLACED, PLACED]
    assert game.finished


def test_illegal_action_and_stepping_after_the_end():
    game = Game(TWO_TOWERS, H1Profile(0, 0), np.zeros(40))
    with pytest.raises(IllegalActionError, match="no purple block"):
        game.step(C["purple"])
    for name in ["red", "red", "blue", "green", "yellow"]:
        game.step(C[name])
    with pytest.raises(RuntimeError, match="over"):
        game.step(C["red"])


def test_horizon_truncates():
    spec = TaskSpec("short", {"red": 2, "blue": 1}, (Subgoal("a", (Need(("red",), 2),)),), ("a",), 3)
    game, rewards, _ = play(spec, H1Profile(0, 0), ["blue", "blue", "red"])
    assert game.over and not game.finished
    assert rewards == pytest.approx([-1, -2, -3])


def test_candidate_fit_follows_refusals_placements_and_completion():
    from hhrc_suite.tasks.observation import CANDIDATE_FIT, ObservationTracker, encode

    spec = TaskSpec(
        "three-goals", {"red": 1, "blue": 1, "green": 1, "yellow": 2},
        (Subgoal("a", (Need(("red",), 1),)), Subgoal("b", (Need(("blue",), 1), Need(("green",), 1))),
         Subgoal("c", (Need(("yellow",), 2),))),
        ("b", "a", "c"), 12,
    )
    game = Game(spec, H1Profile(0.0, 0.0), np.full(spec.horizon, 0.5))
    tracker = ObservationTracker(game)

    def fit():
        obs = encode(game)
        np.testing.assert_array_equal(tracker.obs, obs)  # incremental == full encoding
        return {name: round(float(obs[CANDIDATE_FIT][C[name]]), 3) for name in ("red", "blue", "green", "yellow")}

    # nothing known: h2 may be on any of the three
    assert fit() == {"red": 0.333, "blue": 0.333, "green": 0.333, "yellow": 0.333}
    for color, outcome, expected in (
        ("red", REFUSED, {"red": 0.0, "blue": 0.5, "green": 0.5, "yellow": 0.5}),  # not on a
        ("yellow", REFUSED, {"red": 0.0, "blue": 1.0, "green": 1.0, "yellow": 0.0}),  # not on c: on b
        ("blue", PLACED, {"red": 0.0, "blue": 0.0, "green": 1.0, "yellow": 0.0}),  # b visibly started
        ("green", PLACED, {"red": 0.5, "blue": 0.0, "green": 0.0, "yellow": 0.5}),  # b done: refusals forgotten
    ):
        _, event = game.step(C[color])
        assert event.outcome == outcome
        tracker.update(event)
        assert fit() == expected, color
