"""environments.flags.physics_flags: the act and body switches as their module constants are now."""

import json

from hhrc_suite.environments import human_acts, human_fumble, physics_sleep
from hhrc_suite.environments.flags import physics_flags
from hhrc_suite.models import box_collision, hand_fingers


def test_physics_flags_read_the_constants_when_called(monkeypatch):
    got = physics_flags()
    assert got == {"FINGERS": hand_fingers.FINGERS, "FUMBLE": human_acts.FUMBLE, "HAND_BACK": human_acts.HAND_BACK,
                   "FUMBLE_COME_DOWN": human_fumble.FUMBLE_COME_DOWN,
                   "FUMBLE_AT_PASS": human_fumble.FUMBLE_AT == "pass", "SLEEP": physics_sleep.sleep_on(),
                   "BOXBOX_GUARD": box_collision.installed()}
    assert json.loads(json.dumps(got)) == got
    monkeypatch.setattr(hand_fingers, "FINGERS", not got["FINGERS"])
    monkeypatch.setattr(human_acts, "FUMBLE", not got["FUMBLE"])
    monkeypatch.setattr(human_acts, "HAND_BACK", not got["HAND_BACK"])
    monkeypatch.setattr(human_fumble, "FUMBLE_COME_DOWN", not got["FUMBLE_COME_DOWN"])
    monkeypatch.setattr(human_fumble, "FUMBLE_AT", "spot" if got["FUMBLE_AT_PASS"] else "pass")
    monkeypatch.setattr(physics_sleep, "SLEEP", not got["SLEEP"])
    assert physics_flags() == {k: not v for k, v in got.items() if k != "BOXBOX_GUARD"} | {
        "BOXBOX_GUARD": got["BOXBOX_GUARD"]}  # the guard is installed once a process, not a constant
