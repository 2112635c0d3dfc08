"""HHRCHandover: registration, observables, reset determinism, reward, the full hand-over."""

import numpy as np
import pytest
import robosuite
import robosuite.macros as macros

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.controllers import hand_over, pick, retreat
from hhrc_suite.environments.robosuite_envs import HHRCHandover


@pytest.fixture(scope="module")
def env():
    e = robosuite.make("HHRCHandover", robots="Panda", seed=7, reward_shaping=True)
    yield e
    e.close()


def _pick_and_hand_over(env):
    r1 = pick(env, env.scene.block_pos(0), obj=env.block)
    assert r1.success, r1
    r2 = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
    return r1, r2


def test_registered_and_observables(env):
    assert isinstance(env, HHRCHandover)
    obs = env.reset()
    for key in ["block_pos", "block_quat", "h1_palm_pos", "block_to_h1_palm", "block_in_h1", "gripper_to_block"]:
        assert key in obs, key
    obs, reward, done, info = env.step(np.zeros(env.action_dim))
    assert 0.0 <= reward <= 1.0 and not env._check_success()
    # block lies in the robot's block area, h1's palm near the handover spot
    assert obs["block_pos"][2] == pytest.approx(0.8 + 0.0225, abs=0.005)
    assert np.linalg.norm(obs["h1_palm_pos"][:2] - np.array([0.08, -0.20])) < 0.06


def test_reset_is_seeded():
    a = robosuite.make("HHRCHandover", robots="Panda", seed=11)
    b = robosuite.make("HHRCHandover", robots="Panda", seed=11)
    pa, pb = a.reset()["block_pos"], b.reset()["block_pos"]
    assert np.allclose(pa, pb)
    assert np.allclose(a.h1.target_pos, b.h1.target_pos)
    assert not np.allclose(a.reset()["block_pos"], pa)


def test_pick_and_hand_over_then_h1_carries(env):
    env.reset()
    r_start = env.reward()
    r1, r2 = _pick_and_hand_over(env)
    assert r2.success and r2.reason == "ok", r2
    assert r1.steps + r2.steps <= 100
    assert env._check_success() and env.h1.is_holding(env.block.name)
    assert env.reward() == pytest.approx(1.0) and r_start < 1.0
    assert retreat(env).success
    # h1 now carries the block with its weld
    rel0 = env.scene.block_pos(0) - env.h1.palm_pos
    env.h1.move_to(env.h1.target_pos + np.array([0.10, 0.15, 0.05]), steps=15)
    for _ in range(20):
        env.step(np.zeros(env.action_dim))
    assert env.h1.done
    assert np.linalg.norm(env.scene.block_pos(0) - env.h1.palm_pos - rel0) < 0.01
    assert env._check_success()


def test_staged_rewards_progress(env):
    env.reset()
    r_reach0, r_lift0, r_hand0 = env.staged_rewards()
    assert r_lift0 == 0 and r_hand0 == 0 and 0 < r_reach0 < 0.25
    res = pick(env, env.scene.block_pos(0), obj=env.block)
    assert res.success
    r_reach, r_lift, r_hand = env.staged_rewards()
    assert r_reach > 0.25 and r_lift >= 1.0 and r_hand == 0


def test_simulation_timestep_option_is_local():
    before = macros.SIMULATION_TIMESTEP
    e = robosuite.make("HHRCHandover", robots="Panda", seed=3, simulation_timestep=0.004)
    e.reset()
    assert e.sim.model.opt.timestep == pytest.approx(0.004)
    assert macros.SIMULATION_TIMESTEP == before
    lift = robosuite.make("Lift", robots="Panda", has_offscreen_renderer=False, use_camera_obs=False)
    assert lift.sim.model.opt.timestep == pytest.approx(before)
    r1, r2 = _pick_and_hand_over(e)
    assert r2.success, r2


def test_bad_color():
    with pytest.raises(ValueError, match="unknown block color"):
        robosuite.make("HHRCHandover", robots="Panda", block_color="teal")


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["Sawyer", "IIWA", "UR5e", "Jaco", "Kinova3"])
def test_builds_and_steps_with_each_core_arm(robot):
    e = robosuite.make("HHRCHandover", robots=robot, seed=1)
    obs = e.reset()
    for _ in range(5):
        obs, reward, done, info = e.step(np.zeros(e.action_dim))
    assert np.isfinite(obs["block_pos"]).all() and "h1_palm_pos" in obs
    e.close()
