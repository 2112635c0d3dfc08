"""The act and body switches of the physics body, as they are in this process.

Each is a module constant read from an environment variable at import (tests may set the constant itself);
:func:`physics_flags` reads the constants when called, so a benchmark can record which acts and hands ran.
"""

from __future__ import annotations

from hhrc_suite.environments import human_acts, human_fumble, physics_sleep
from hhrc_suite.models import box_collision, hand_fingers


def physics_flags() -> dict[str, bool]:
    """``{"FINGERS", "FUMBLE", "HAND_BACK", "FUMBLE_COME_DOWN", "FUMBLE_AT_PASS", "SLEEP", "BOXBOX_GUARD"}``, each
    the value its constant has now:

    * ``FINGERS``: ``models.hand_fingers.FINGERS`` (``HHRC_FINGERS``, default on): hands with fingers that move,
      else the rigid mitten;
    * ``FUMBLE``: ``environments.human_acts.FUMBLE`` (``HHRC_FUMBLE``, default on): a drop is a fumble off h1's
      turned palm, else a put-down;
    * ``HAND_BACK``: ``environments.human_acts.HAND_BACK`` (``HHRC_HAND_BACK``, default on): h1 offers a refused
      block back to h2, else puts it down;
    * ``FUMBLE_COME_DOWN``: ``environments.human_fumble.FUMBLE_COME_DOWN`` (``HHRC_FUMBLE_COME_DOWN``, default
      off): a fumble's turn raised for the palm-up pose comes down as it turns;
    * ``FUMBLE_AT_PASS``: ``environments.human_fumble.FUMBLE_AT == "pass"`` (``HHRC_FUMBLE_AT=pass|spot``, default
      pass since 2026-12-24's fourteenth session): a fumble happens at the pass point (human_pass_fumble.py: the
      block falls from there and h1 puts it back), else beside a free spot of the robot's side;
    * ``SLEEP``: ``environments.physics_sleep.sleep_on()`` (``HHRC_SLEEP=0|1``, default on where the box-box guard
      is installed, since 2026-12-25's eighteenth session): MuJoCo's sleeping islands (resting blocks leave
      collision and the solver until touched; not bit for bit with sleeping off);
    * ``BOXBOX_GUARD``: ``models.box_collision.installed()`` (``HHRC_BOXBOX_GUARD=0`` never installs it): MuJoCo's
      box-box contacts deeper than the boxes' overlap are dropped (bit for bit where there are none).

    The first call builds and installs the guard (``physics_sleep.sleep_on``), as the first model build does.
    """
    return {"FINGERS": bool(hand_fingers.FINGERS), "FUMBLE": bool(human_acts.FUMBLE),
            "HAND_BACK": bool(human_acts.HAND_BACK), "FUMBLE_COME_DOWN": bool(human_fumble.FUMBLE_COME_DOWN),
            "FUMBLE_AT_PASS": human_fumble.FUMBLE_AT == "pass",
            "SLEEP": bool(physics_sleep.sleep_on()), "BOXBOX_GUARD": box_collision.installed()}
