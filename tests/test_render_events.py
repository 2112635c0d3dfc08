"""benchmarks/render_events.py: its event finder picks each kind's control steps; a saved state renders as live."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "render_events.py"


@pytest.fixture(scope="module")
def ev():
    spec = importlib.util.spec_from_file_location("render_events", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _timeline(acts):
    """Entries as the hook writes them: acts = [(uid, script, block, [(stage, first, last), ...])]."""
    out = []
    for uid, name, block, stages in acts:
        for stage, first, last in stages:
            out += [{"step": t, "uid": uid, "script": name, "block": block, "stage": stage} for t in range(first, last + 1)]
    return sorted(out, key=lambda e: e["step"])


def _event(step, block, outcome, **kw):
    return {"step": step, "block": block, "outcome": outcome, "hesitated": False, "completed": False, "level": None, **kw}


def test_finder_picks_the_stages_of_the_act_of_the_asked_kind(ev):
    place = [("robot_lets_go", 10, 14), ("h2_reaches", 15, 25), ("take", 26, 27), ("h2_lifts", 28, 33),
             ("carry", 34, 49), ("lower", 50, 59), ("set_down", 60, 61), ("rise", 62, 69)]
    drop = [("robot_lets_go", 100, 104), ("turn", 105, 112), ("slips", 113, 114), ("lands", 115, 120)]
    rec = {"timeline": _timeline([(0, "place", 3, place), (1, "drop", 5, drop)]),
           "events": [_event(10, 3, "placed", level=0), _event(100, 5, "dropped")],
           "transfers": [{"step": 10, "block": 3, "from": "robot", "to": "h1"},
                         {"step": 27, "block": 3, "from": "h1", "to": "h2"}]}
    got = ev.find_frames("pass", rec)
    assert got["steps"] == [20, 27, 33] and not got["fallback"] and got["act"] == "place"
    assert ev.find_frames("place", rec)["steps"] == [41, 59, 69]
    assert ev.find_frames("drop", rec)["steps"] == [105, 113, 120]  # the turn's start, the slip's start, the landing's end
    assert ev.find_frames("handover", rec)["steps"] == [1, 10, 18]  # 14 before the robot -> h1 change: clipped at 1
    # kinds whose event the episode does not have
    for kind in ("stack", "refusal", "mispass", "hesitation"):
        assert ev.find_frames(kind, rec) is None
    # a block on top of a tower is a stack, not a place
    rec["events"][0]["level"] = 1
    assert ev.find_frames("place", rec) is None and ev.find_frames("stack", rec)["steps"] == [41, 59, 69]


def test_use_flags_picks_the_drops_and_the_refusals_frames_and_views(ev):
    default = {"FINGERS": True, "FUMBLE": True, "HAND_BACK": True, "FUMBLE_COME_DOWN": False}
    assert ev.FRAMES["drop"] == ev.FUMBLE_FRAMES and ev.FRAMES["refusal"] == ev.HAND_BACK_FRAMES  # the defaults
    views = dict(ev.VIEWS)
    try:
        ev.use_flags({**default, "FUMBLE": False, "HAND_BACK": False})
        assert ev.FRAMES["drop"] == ev.PUT_DOWN_FRAMES and [s for s, _, _ in ev.FRAMES["drop"][1]] == ["lower", "let_go", "rise"]
        assert ev.FRAMES["refusal"] == ev.REFUSAL_PUT_DOWN_FRAMES
        assert ev.VIEWS["drop"][0] == ev.VIEWS["refusal"][0] == "sideview"
    finally:
        ev.use_flags(default)
    assert ev.FRAMES["drop"] == ev.FUMBLE_FRAMES and ev.FRAMES["refusal"] == ev.HAND_BACK_FRAMES and ev.VIEWS == views


def test_finder_falls_back_to_the_acts_span_when_a_stage_is_renamed(ev):
    rec = {"timeline": _timeline([(0, "drop", 2, [("fumble", 40, 59), ("pick_up", 60, 79)])]),
           "events": [_event(40, 2, "dropped")], "transfers": []}
    got = ev.find_frames("drop", rec)
    assert got["fallback"] and got["steps"] == [50, 60, 69]  # 1/4, 1/2, 3/4 of steps 40..79


def test_finder_on_a_short_physics_episode(ev):
    """The drop scenario in hhrc/Build-v0 (one handover, no renderer): the finder picks steps of the drop act."""
    import gymnasium as gym

    import hhrc_suite  # noqa: F401
    from hhrc_suite.environments.flags import physics_flags
    from hhrc_suite.tasks.spec import COLOR_INDEX, TaskSpec

    ev.use_flags(physics_flags())  # as main() does: the frames of the acts this process plays
    env = gym.make("hhrc/Build-v0", task=TaskSpec.from_dict(ev.task_for("drop")))
    log = ev.EpisodeLog(keep_states=False)
    env.reset(seed=0)
    env.unwrapped.on_control_step = log.note
    _, _, _, _, info = env.step(COLOR_INDEX["red"])
    rec = log.record(env.unwrapped.sim_env)
    env.close()
    assert info["outcome"] == "dropped" and [e["outcome"] for e in rec["events"]] == ["dropped"]
    got = ev.find_frames("drop", rec)
    spans = ev.act_spans(rec["timeline"])
    act = next(s for s in spans if s["start"] == rec["events"][0]["step"])
    assert got["event"]["outcome"] == "dropped" and got["act"] == act["name"]
    assert act["start"] <= got["steps"][0] < got["steps"][1] < got["steps"][2] <= act["end"] + 1
    at = {e["step"]: e["stage"] for e in rec["timeline"]}
    if not got["fallback"]:  # a frame at a stage's start or end, without offset, is in that stage
        for (stage, where, off), step in zip(ev.FRAMES["drop"][1], got["steps"]):
            if off == 0 and where in ("start", "end"):
                assert at[step] == stage
    # the act starts when h1 takes the block from the robot: the handover frames are around that step
    handover = ev.find_frames("handover", rec)
    assert handover["steps"][1] == rec["events"][0]["step"] == rec["transfers"][0]["step"]
    for kind in ("pass", "place", "stack", "refusal", "mispass", "hesitation"):
        assert ev.find_frames(kind, rec) is None


@pytest.mark.slow
def test_a_saved_state_renders_as_the_live_one(ev):
    """A frame rendered after the episode from a saved state equals the one rendered live at that step (EGL)."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    import gymnasium as gym

    import hhrc_suite  # noqa: F401
    from hhrc_suite.tasks.spec import COLOR_INDEX, TaskSpec

    env = gym.make("hhrc/Build-v0", task=TaskSpec.from_dict(ev.task_for("drop")), render_mode="rgb_array",
                   camera="hhrc_handover", width=64, height=48)
    log, live = ev.EpisodeLog(), {}
    env.reset(seed=0)

    def hook(e):
        log.note(e)
        if e.timestep in (60, 150):
            e.sim.forward()  # the state after the step (mj_step leaves the kinematics of the one before)
            live[e.timestep] = env.unwrapped.render_frame("hhrc_handover", 64, 48)

    env.unwrapped.on_control_step = hook
    env.step(COLOR_INDEX["red"])
    for step, frame in live.items():
        again = log.render_at(env, step, "handover", 64, 48)
        assert again.shape == (48, 64, 3) and np.array_equal(again, frame)
    assert not np.array_equal(live[60], live[150])
    env.close()
