"""The robosuite 1.5.2 private attributes the package uses, each where robosuite has no public route.

Only this module touches robosuite's underscore names (``tests/test_no_private_reach.py`` fails on any other
module that does), so a robosuite release that renames one breaks here, in one place. Where a public route
exists, use it instead: the robot's joint and actuator indices are in :mod:`hhrc_suite.controllers.robot_indexes`.
Imports nothing: ``import hhrc_suite`` stays free of robosuite and mujoco.
"""

from __future__ import annotations


def mj_model(sim):
    """The raw ``mujoco.MjModel`` under robosuite's ``MjSim`` (what the ``mujoco.*`` functions take)."""
    # robosuite's MjModel wrapper has no public accessor; its own MjSim.step and renderer read model._model too
    return sim.model._model


def mj_data(sim):
    """The raw ``mujoco.MjData`` under robosuite's ``MjSim``."""
    # as mj_model: robosuite's MjData wrapper keeps it only as data._data
    return sim.data._data


def actuator_indexes_by_part(robot) -> dict:
    """robosuite's actuator ids of each of ``robot``'s parts ("right", "right_gripper", ...), as its ``control``
    uses them."""
    # built in robosuite's setup_references from the private arm split (_joint_split_idx); no public accessor
    return robot._ref_actuators_indexes_dict


def enabled_parts(robot) -> dict:
    """The part -> enabled dict that robosuite's ``control`` passes to ``composite_controller.run_controller``."""
    # robosuite exposes only is_part_enabled(name) part by part, not the dict run_controller takes
    return robot._enabled_parts


def advance_observable_clock(o, dt: float) -> bool:
    """Where robosuite 1.5.2's ``Observable.update(timestep=dt)`` would only add ``dt`` to ``o``'s clock (enabled, not
    sampling, its period not ended), do that and return False; True where ``update`` must run; False if disabled."""
    # update() is the only public route to the clock, its flag, period and delay (is_enabled(): one more call a substep)
    if not o._enabled:
        return False
    t = o._time_since_last_sample + dt
    if (not o._sampled and o._sampling_timestep - o._current_delay >= t) or t >= o._sampling_timestep:
        return True
    o._time_since_last_sample = t
    return False


def wrap_load_model(env, after) -> None:
    """Make ``env``'s model build (robosuite's ``_load_model``, run at every hard reset) call ``after()`` when done."""
    # _load_model is robosuite's hook for subclasses; an env we did not define can only be wrapped on the instance
    load_model = env._load_model

    def load_model_then_after():
        load_model()
        after()

    env._load_model = load_model_then_after
