"""MuJoCo's sleeping islands in the physics body: on by default where the box-box guard is installed
(``models.box_collision``, built with the system's C compiler on first use); ``HHRC_SLEEP=0`` turns them off,
``HHRC_SLEEP=1`` on even without the guard. Not bit for bit with sleeping off.

MuJoCo 3.9 can put a kinematic tree to sleep once it has moved less than ``opt.sleep_tolerance`` for ``mjMINAWAKE``
(10) steps: a sleeping tree is left out of collision, the constraint solver and integration until an awake body
touches it (or it is pushed by an equality constraint) and wakes it. In this scene only the blocks can sleep (the
compiler marks the robot and the hands, which have actuators, never to sleep), and blocks resting on the table are
most of MuJoCo's work: in task seed 9's random task 1 (2026-12-24) 95% of the 78 contacts of a substep were
block-table pairs, and at four sampled control steps a substep cost 48-209 us with sleeping against 130-275 us without
(1-12 contacts instead of 76-83).

What it changes: a resting block is frozen where it came to rest instead of creeping by solver residuals; a sleeping
block has no contacts in the contact list, so :func:`asleep_bodies` lets the scene count it as resting
(``models.scene.HHRCScene``), and the contact monitor sees its resting penetration only while it was awake. A block
landing on a sleeping one meets MuJoCo's phantom box-box contact (mujoco#3476, ``benchmarks/sleep_contact_probe.py``)
unless the guard drops it, hence the default. Without the guard (no compiler, ``HHRC_BOXBOX_GUARD=0``) sleeping stays
off, with a warning where the guard could not be built. Measured against sleeping off in docs/physics.md. Read at
import (``SLEEP``: True, False, or None for the default); tests may set ``SLEEP`` itself;
``environments.flags.physics_flags()`` records :func:`sleep_on` and whether the guard is installed.
"""

from __future__ import annotations

import os
import warnings

import numpy as np

from hhrc_suite.models import box_collision
# asleep_bodies: a query of the model layer (the scene counts asleep blocks as resting); re-exported here
from hhrc_suite.models.scene import asleep_bodies  # noqa: F401
from hhrc_suite.robosuite_internals import mj_model

SLEEP: bool | None = {"1": True, "0": False}.get(os.environ.get("HHRC_SLEEP", ""))
_warned = False


def sleep_on() -> bool:
    """Whether models built now sleep (where they can: :func:`sleep_refusal`): ``SLEEP`` where set, else whether
    the box-box guard is installed (the first call builds and installs it)."""
    guarded = box_collision.install()
    return SLEEP if SLEEP is not None else guarded


def _warn_once(message: str) -> None:
    global _warned
    if not _warned:
        _warned = True
        warnings.warn(message, RuntimeWarning, stacklevel=3)


def sleep_refusal(sim) -> str | None:
    """Why MuJoCo 3.9 cannot sleep in ``sim``'s model, or None: a tendon equality constraint (robosuite's Robotiq
    and Jaco grippers couple their fingers by one) stops every step with "mj_wakeEquality: tendon equality does not
    yet support sleeping"."""
    import mujoco

    m = mj_model(sim)
    if not hasattr(mujoco.mjtEnableBit, "mjENBL_SLEEP"):
        return f"MuJoCo {mujoco.__version__} has no sleeping islands (3.9 added them)"
    if np.any(m.eq_type == int(mujoco.mjtEq.mjEQ_TENDON)):
        return "the model has a tendon equality constraint (MuJoCo 3.9 cannot sleep with one)"
    return None


def apply_sleep(sim, sleeper_bodies=()) -> None:
    """Sleeping on in ``sim``'s model where :func:`sleep_on`, off where not (called at every model build). Only the
    trees of ``sleeper_bodies`` (the blocks) may sleep: every other tree is marked never to (a mocap-driven mitten
    hand without finger actuators fell asleep and MuJoCo stopped with "found sleeping tree in island"). A model
    MuJoCo cannot sleep in (``sleep_refusal``) keeps it off, with a warning that names why where ``HHRC_SLEEP=1``
    asked for it."""
    import mujoco

    on = sleep_on()
    if SLEEP is None and not on and box_collision.status() != "HHRC_BOXBOX_GUARD=0":
        _warn_once(f"MuJoCo's sleeping islands stay off (the physics of HHRC_SLEEP=0 HHRC_BOXBOX_GUARD=0, slower): the "
                   f"box-box guard is not installed ({box_collision.status()})")
    if SLEEP and not box_collision.installed():
        _warn_once(f"HHRC_SLEEP=1 without the box-box guard ({box_collision.status()}): a block landing on a "
                   "sleeping one can meet MuJoCo's phantom contact (mujoco#3476)")
    why = sleep_refusal(sim) if on else None
    if why and SLEEP:
        warnings.warn(f"HHRC_SLEEP=1 ignored for this model: {why}", RuntimeWarning, stacklevel=2)
    if not hasattr(mujoco.mjtEnableBit, "mjENBL_SLEEP"):
        return
    m, bit = mj_model(sim), int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    on = on and why is None
    m.opt.enableflags = (m.opt.enableflags | bit) if on else (m.opt.enableflags & ~bit)
    if on:
        trees = {int(m.body_treeid[b]) for b in sleeper_bodies}
        for t in range(m.ntree):
            if t not in trees:
                m.tree_sleep_policy[t] = int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)
