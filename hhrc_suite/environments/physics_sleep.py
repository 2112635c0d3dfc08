"""``HHRC_SLEEP=1`` (off by default): MuJoCo's sleeping islands in the physics body. Not bit for bit.

MuJoCo 3.9 can put a kinematic tree to sleep once it has moved less than ``opt.sleep_tolerance`` for ``mjMINAWAKE``
(10) steps: a sleeping tree is left out of collision, the constraint solver and integration until an awake body
touches it (or it is pushed by an equality constraint) and wakes it. In this scene only the blocks can sleep (the
compiler marks the robot and the hands, which have actuators, never to sleep), and blocks resting on the table are
most of MuJoCo's work: in task seed 9's random task 1 (2026-12-24) 95% of the 78 contacts of a substep were
block-table pairs, and at four sampled control steps a substep cost 48-209 us with sleeping against 130-275 us without
(1-12 contacts instead of 76-83).

What it changes: a resting block is frozen where it came to rest instead of creeping by solver residuals; a sleeping
block has no contacts in the contact list, so :func:`asleep_bodies` lets the scene count it as resting
(``models.scene.HHRCScene``), and the contact monitor sees its resting penetration only while it was awake.
Measured against the default in docs/physics.md (fifteenth session, speed2). Read at import; tests may set
``SLEEP`` itself; ``environments.flags.physics_flags()["SLEEP"]`` records it.
"""

from __future__ import annotations

import os

# asleep_bodies: a query of the model layer (the scene counts asleep blocks as resting); re-exported here
from hhrc_suite.models.scene import asleep_bodies  # noqa: F401
from hhrc_suite.robosuite_internals import mj_model

SLEEP = os.environ.get("HHRC_SLEEP", "0") == "1"


def apply_sleep(sim) -> None:
    """Sleeping on in ``sim``'s model where ``SLEEP`` is set, off where not (called at every model build)."""
    import mujoco

    m, bit = mj_model(sim), int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    m.opt.enableflags = (m.opt.enableflags | bit) if SLEEP else (m.opt.enableflags & ~bit)

