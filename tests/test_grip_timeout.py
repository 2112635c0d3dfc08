"""A grip that ends on its ``GRIP_WAIT`` timeout without both sides pressing the block (``hand_grip.grip_held``) takes
nothing from the table (the mis-pass's takes; h2's pass take still welds on contact, see its test): the take after it
is refused as one without contact is (``human_retake``: the hand opens, reaches again and
takes it, or leaves it), and h1 about to turn over holding a block opens and closes again first (``GRIP_AGAIN``).
Before: the take welded on the thumb's touch alone and h1 held the block palm down without fingers around it (task
seed 8, episode 12: 5 such steps). The timeout is forced: ``HandDriver.fingers_touching`` of the gripping hand says
no during one chosen grip stage only (the grips, reaches and contacts are otherwise the real ones)."""

import gymnasium as gym

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.block_state import PLACED_STATE
from hhrc_suite.models.hands import HandDriver
from hhrc_suite.tasks.spec import COLOR_INDEX, H1Profile, Need, Subgoal, TaskSpec


def task(**h1) -> TaskSpec:
    """3 red blocks, one sub-goal of 2 red: the first handover is the mistake asked for (or a place)."""
    return TaskSpec("grips", {"red": 3}, (Subgoal("one", (Need(("red",), 2),)),), ("one",), 8, H1Profile(0.0, 0.0, **h1))


def time_out(monkeypatch, box: dict, hand: str, after: str | None) -> dict:
    """``hand``'s fingers never press both sides during its first ``<hand>_grips`` stage of the running script that
    comes after a stage called ``after`` (any, with None): that grip times out."""
    real, seen = HandDriver.fingers_touching, {"forced": 0, "stage": None}

    def fingers_touching(self, name, force=None):
        e = box.get("env")
        sc = None if e is None else e.script
        if e is not None and self is e.scene.drivers[hand] and sc is not None and sc.stage_name == f"{hand}_grips":
            st = sc.stages[sc.stage_index]
            before = [s.name for s in sc.stages[:sc.stage_index]]
            if seen["stage"] is None and (after is None or after in before):
                seen["stage"] = st
            if st is seen["stage"]:
                seen["forced"] += 1
                return False
        return real(self, name, force)

    monkeypatch.setattr(HandDriver, "fingers_touching", fingers_touching)
    return seen


def play(monkeypatch, hand, after, **h1):
    env = gym.make("hhrc/Build-v0", task=task(**h1))
    box = {}
    seen = time_out(monkeypatch, box, hand, after)
    env.reset(seed=0)
    e = box["env"] = env.unwrapped.sim_env
    names = []

    def hook(s):
        st = s.script.stage_name if s.script is not None else None
        if st is not None and (not names or names[-1] != st):
            names.append(st)
    e.on_control_step = hook
    out = env.step(COLOR_INDEX["red"])
    return env, e, out, names, seen


def test_a_mispass_take_from_the_table_after_a_timed_out_grip_welds_nothing_and_reaches_again(monkeypatch):
    """h1's grip on the block h2 set down in front of it times out: its take welds nothing (no ``table -> h1``
    transfer then), it opens, rises, reaches again, grips and takes it, and puts it back as the game says."""
    env, e, (o, r, term, trunc, info), names, seen = play(monkeypatch, "h1", "h2_rest", mispass=0.999)
    try:
        assert info["outcome"] == "mispassed" and seen["forced"] > 0
        assert names.count("h1_takes") == 2 and "h1_up" in names and "h1_gives_up" not in names, names
        assert [(t["from"], t["to"]) for t in e.transfers] == [("robot", "h1"), ("table", "h2"), ("table", "h1")]
        first, second = [k for k, n in enumerate(names) if n == "h1_takes"]
        assert "h1_grips" in names[first:second] and "let_go" in names[second:]
        assert not any(f.startswith("take_without_contact") for f in e.physical_failures)
        assert e.h1.holding is None and e.h2.holding is None and not trunc
        assert e.h1.grip_held and "grips_held" not in vars(e)  # the last grip held: the driver's, not the env's
        env.reset(seed=1)
        assert not e.scene.drivers["h1"].grip_held and not e.scene.drivers["h2"].grip_held  # reset with the hands
    finally:
        env.close()


def test_a_pass_take_after_a_timed_out_grip_still_takes_on_contact(monkeypatch):
    """h2's pass take is the one take that still welds after a timed-out grip (on measured contact, as before
    4fb8137): refusing it there made the IIWA's h2 set block4 2 cm off its slot
    (test_arms.py::test_build_iiwa_goes_over_home_when_the_joint_way_home_sweeps_the_handed_block). One take, and
    the place goes on (the block on its tower)."""
    env, e, (o, r, term, trunc, info), names, seen = play(monkeypatch, "h2", None)
    try:
        i = info["physics"]["primitives"]["block"]["index"]
        assert info["outcome"] == "placed" and seen["forced"] > 0
        assert names.count("take") == 1 and "set_down" in names and "h2_gives_up" not in names, names
        assert [(t["from"], t["to"]) for t in e.transfers] == [("robot", "h1"), ("h1", "h2")]
        assert e.block_state[i] == PLACED_STATE and e.subgoals_built() == [1] and not trunc
    finally:
        env.close()


def test_h1_does_not_turn_over_after_a_timed_out_grip_it_closes_again(monkeypatch):
    """h1's grip before it turns over holding the block (here a mis-pass's, over its own side) times out: it opens
    and closes again before it turns over, and the act goes on as before."""
    env, e, (o, r, term, trunc, info), names, seen = play(monkeypatch, "h1", None, mispass=0.999)
    try:
        assert info["outcome"] == "mispassed" and seen["forced"] > 0
        k = names.index("turn_over")
        assert names[:k].count("h1_grips") == 2 and "h1_opens" in names[:k], names
        assert e.h1.holding is None and e.h2.holding is None and not trunc
    finally:
        env.close()
