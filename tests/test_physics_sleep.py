"""MuJoCo's sleeping islands (environments/physics_sleep.py, on by default with the box-box guard): resting blocks fall asleep and drop out of the contact
list, the scene still counts them as resting (not in flight, not landing), and with the flag off nothing sleeps."""

import numpy as np
import pytest

from hhrc_suite.environments import physics_sleep
from hhrc_suite.environments.build_physics import HHRCBuild
from hhrc_suite.environments.flags import physics_flags


def _settled(monkeypatch, on: bool, steps: int = 30):
    monkeypatch.setattr(physics_sleep, "SLEEP", on)
    env = HHRCBuild(robots="Panda", task="two-towers", seed=3)
    env.reset()
    hold = np.zeros(env.action_dim)
    hold[-1] = -1.0
    for _ in range(steps):
        env.step(hold)
    return env


def test_resting_blocks_sleep_and_count_as_resting(monkeypatch):
    env = _settled(monkeypatch, True)
    ids = env.scene.block_body_ids
    asleep = physics_sleep.asleep_bodies(env.sim, ids)
    assert physics_flags()["SLEEP"] is True
    assert len(asleep) == len(ids)  # every block rests on the table
    d = env.sim.data
    touching = {int(env.sim.model.geom_bodyid[g]) for c in range(d.ncon)
                for g in (d.contact[c].geom1, d.contact[c].geom2)}
    assert not touching & set(ids)  # their contacts are left out of the list ...
    assert env.scene.blocks_in_flight() == 0 and env.scene.blocks_landing() == 0  # ... yet none counts as falling
    pos = env.blocks_pos()
    for _ in range(5):
        env.step(np.r_[np.zeros(env.action_dim - 1), -1.0])
    assert np.array_equal(pos, env.blocks_pos())  # frozen where they came to rest
    env.close()


def test_with_sleeping_off_nothing_sleeps(monkeypatch):
    env = _settled(monkeypatch, False, steps=15)
    import mujoco

    assert not env.sim.model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    assert physics_sleep.asleep_bodies(env.sim, env.scene.block_body_ids) == set()
    assert env.sim.data.ncon >= len(env.blocks) and physics_flags()["SLEEP"] is False
    env.close()


def test_only_blocks_may_sleep_and_a_mitten_hand_steps(monkeypatch):
    """A mocap-driven mitten hand (no finger actuators) could fall asleep and MuJoCo stopped with "found sleeping
    tree in island"; only the blocks' trees may sleep now."""
    import mujoco

    from hhrc_suite.models import hand_fingers
    from hhrc_suite.robosuite_internals import mj_model

    monkeypatch.setattr(hand_fingers, "FINGERS", False)
    env = _settled(monkeypatch, True, steps=40)  # raised before at the first steps
    m = mj_model(env.sim)
    block_trees = {int(m.body_treeid[b]) for b in env.scene.block_body_ids}
    never = int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER)
    assert all((m.tree_sleep_policy[t] == never) == (t not in block_trees) for t in range(m.ntree))
    assert physics_sleep.asleep_bodies(env.sim, env.scene.block_body_ids)  # the blocks still sleep
    env.close()


def test_a_model_with_a_tendon_equality_keeps_sleep_off_with_a_warning(monkeypatch):
    """MuJoCo 3.9 stops every step of such a model ("tendon equality does not yet support sleeping"; robosuite's
    Robotiq and Jaco grippers couple their fingers by one): the flag is refused for it, by name."""
    import mujoco
    from robosuite.utils.binding_utils import MjSim

    from hhrc_suite.robosuite_internals import mj_model

    xml = """<mujoco><worldbody><body><joint name="a" type="hinge"/><geom size=".05"/></body>
      <body pos="0.3 0 0"><joint name="b" type="hinge"/><geom size=".05"/></body></worldbody>
      <tendon><fixed name="t"><joint joint="a" coef="1"/><joint joint="b" coef="-1"/></fixed></tendon>
      <equality><tendon tendon1="t"/></equality></mujoco>"""
    sim = MjSim(mujoco.MjModel.from_xml_string(xml))
    monkeypatch.setattr(physics_sleep, "SLEEP", True)
    assert "tendon equality" in physics_sleep.sleep_refusal(sim)
    with pytest.warns(RuntimeWarning, match="HHRC_SLEEP=1 ignored for this model: the model has a tendon equality"):
        physics_sleep.apply_sleep(sim)
    assert not mj_model(sim).opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    sim.step()  # steps (with sleeping on it raised mujoco.FatalError)


if __name__ == "__main__":
    pytest.main([__file__, "-q"])
