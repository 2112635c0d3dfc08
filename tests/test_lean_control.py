"""The lean per-substep control (environments/lean_control.py) and the vectorised contact check give robosuite's
values bit for bit: the same state after every control step as robosuite's own path (``LEAN_SUBSTEPS = False``, and
robosuite's own observable loop), the same observations and observable clocks."""

import numpy as np
import pytest

from hhrc_suite.environments import build_physics
from hhrc_suite.environments.build_physics import HHRCBuild
from hhrc_suite.environments.lean_control import as_slice, mass_matrix_index


def _make(lean: bool, monkeypatch):
    monkeypatch.setattr(build_physics, "LEAN_SUBSTEPS", lean)
    env = HHRCBuild(robots="Panda", task="two-towers", seed=3)
    env.reset()
    return env


def _state(env):
    d = env.sim.data
    return np.concatenate([d.qpos, d.qvel, d.ctrl, d.qacc]).tobytes()


def _buffers(env):
    r = env.robots[0]
    bufs = [r.recent_qpos, r.recent_actions, r.recent_torques] + [
        b[arm] for arm in r.arms for b in (r.recent_ee_forcetorques, r.recent_ee_pose, r.recent_ee_vel,
                                             r.recent_ee_vel_buffer, r.recent_ee_acc)]
    # (robosuite's torques buffer holds objects, the torques being None in robosuite 1.5.2: compared by repr)
    return [[a.tobytes() if a.dtype != object else repr(a.tolist())
             for a in (np.asarray(getattr(b, n)) for n in ("buf", "last", "current") if hasattr(b, n))] for b in bufs]


def test_lean_substeps_same_state_bit_for_bit(monkeypatch):
    lean, plain = _make(True, monkeypatch), _make(False, monkeypatch)
    # robosuite's own observable loop (HHRCEnv's clock: the model's timestep) on the plain env
    plain._update_observables = lambda force=False: [
        o.update(timestep=float(plain.sim.model.opt.timestep), obs_cache=plain._obs_cache, force=force)
        for o in plain._observables.values()]
    c = lean.robots[0].part_controllers["right"]
    assert "run_controller" in c.__dict__ and "update" in c.__dict__  # the lean path is the one played
    assert "run_controller" not in plain.robots[0].part_controllers["right"].__dict__
    assert "control" in lean.robots[0].__dict__ and "control" not in plain.robots[0].__dict__  # (lean_robot.py)
    rng = np.random.default_rng(0)
    for k in range(40):
        a = np.concatenate([rng.uniform(-0.6, 0.6, lean.action_dim - 1), [1.0 if k > 20 else -1.0]])
        if k == 25:  # joint-space homing between control steps (JointPD, gripper ctrl kept)
            for e in (lean, plain):
                e.arm_joint_target = e.arm_qpos() + 0.05
        o1, _, _, _ = lean.step(a)
        o2, _, _, _ = plain.step(a)
        assert _state(lean) == _state(plain), k
        assert o1.keys() == o2.keys() and all(np.array_equal(o1[n], o2[n]) for n in o1), k
        clocks = [[(o._time_since_last_sample, o._sampled) for o in e._observables.values()] for e in (lean, plain)]
        assert clocks[0] == clocks[1], k
        assert _buffers(lean) == _buffers(plain), k  # robosuite's proprioceptive buffers, pushed at each control step
    lean.close()
    plain.close()


def test_contact_check_is_robosuites(monkeypatch):
    from robosuite.utils.sim_utils import check_contact as robosuite_check

    from hhrc_suite.controllers.runner import check_contact

    env = _make(True, monkeypatch)
    names = [n for n in env.sim.model.geom_names if n]
    rng = np.random.default_rng(1)
    gripper = env.robots[0].gripper["right"]
    for k in range(30):
        env.step(np.concatenate([rng.uniform(-1, 1, env.action_dim - 1), [1.0]]))
        d = env.sim.data
        touching = [env.sim.model.geom_id2name(int(g)) for g in d.contact.geom1[: d.ncon]]
        for _ in range(10):
            a = [str(n) for n in rng.choice(names, 3)] + [str(rng.choice(touching))] if touching else []
            b = [str(n) for n in rng.choice(names, 3)]
            for other in (b, None, b[0]):
                assert check_contact(env.sim, a, other) == robosuite_check(env.sim, a, other)
        for blk in env.blocks:
            assert check_contact(env.sim, gripper, blk) == robosuite_check(env.sim, gripper, blk)
            assert env.check_contact(blk) == robosuite_check(env.sim, blk)
    env.close()


def test_mass_matrix_gather_and_slices(monkeypatch):
    import mujoco

    env = _make(True, monkeypatch)
    m, d = env.sim.model._model, env.sim.data._data
    dofs = np.asarray(env.robots[0].part_controllers["right"].qvel_index)
    idx = mass_matrix_index(m, dofs)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, full, d.qM)
    old = full[dofs, :][:, dofs]
    new = d.qM[idx].T
    assert np.array_equal(old, new) and old.flags["F_CONTIGUOUS"] == new.flags["F_CONTIGUOUS"]
    assert as_slice([3, 4, 5]) == slice(3, 6)
    assert isinstance(as_slice([3, 5]), np.ndarray)
    env.close()


if __name__ == "__main__":
    pytest.main([__file__, "-q"])
