"""HHRC_SLEEP (environments/physics_sleep.py, off by default): resting blocks fall asleep and drop out of the contact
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


def test_off_by_default_nothing_sleeps(monkeypatch):
    env = _settled(monkeypatch, False, steps=15)
    import mujoco

    assert not env.sim.model.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    assert physics_sleep.asleep_bodies(env.sim, env.scene.block_body_ids) == set()
    assert env.sim.data.ncon >= len(env.blocks) and physics_flags()["SLEEP"] is False
    env.close()


if __name__ == "__main__":
    pytest.main([__file__, "-q"])
