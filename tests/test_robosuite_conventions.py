"""robosuite's conventions kept by HHRCHandover and HHRCBuild: its GymWrapper works on both, no
attribute the wrapper sets is reused, ``reward_range`` is true, ``deterministic_reset`` and a
caller's ``placement_initializer`` are honoured, the reward is computed from the state, and a
robot name robosuite does not know is a clear error at construction."""

import gymnasium as gym
import numpy as np
import pytest
import robosuite
from robosuite.environments.base import REGISTERED_ENVS
from robosuite.utils.placement_samplers import UniformRandomSampler
from robosuite.wrappers import GymWrapper

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.controllers import hand_over, pick
from hhrc_suite.tasks.spec import H1Profile, Need, Subgoal, TaskSpec


def tiny_task() -> TaskSpec:
    """2 blocks; h2 wants blue first, so red first is refused."""
    return TaskSpec(
        "tiny", {"red": 1, "blue": 1},
        (Subgoal("base", (Need(("red",), 1),)), Subgoal("top", (Need(("blue",), 1),))),
        ("top", "base"), 6, H1Profile(0.0, 0.0),
    )


@pytest.mark.parametrize("name, kwargs", [("HHRCHandover", {}), ("HHRCBuild", {"task": tiny_task()})])
def test_gym_wrapper_resets_and_steps(name, kwargs):
    env = GymWrapper(robosuite.make(name, robots="Panda", seed=0, **kwargs))
    try:
        obs, info = env.reset(seed=0)
        assert obs.ndim == 1 and np.isfinite(obs).all()
        for _ in range(3):
            obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            lo, hi = env.env.reward_range
            assert lo <= reward <= hi and np.isfinite(obs).all()
        assert env.env.spec is None  # the wrapper's own attribute, not the task
        if name == "HHRCBuild":
            assert isinstance(env.env.task_spec, TaskSpec) and env.env.task_spec.name == "tiny"
    finally:
        env.close()


def test_our_gym_wrapper_reports_the_envs_reward_range():
    from hhrc_suite.environments.wrappers import HHRCGymWrapper

    env = HHRCGymWrapper(robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=0))
    try:
        assert env.reward_range == (-6.0, 0.0)
        obs, _ = env.reset()
        assert env.step(np.zeros(env.action_space.shape))[1] == 0.0
    finally:
        env.close()


def test_reward_range_is_true():
    build = robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=0, reward_scale=2.0)
    assert build.reward_range == (-2.0 * 6, 0.0)  # Eq. (1) is never positive, at least -horizon a step
    build.close()
    handover = robosuite.make("HHRCHandover", robots="Panda", seed=0)
    assert handover.reward_range == (0.0, 1.0)
    handover.close()


def test_base_class_is_not_a_robosuite_env():
    assert "HHRCEnv" not in REGISTERED_ENVS
    assert {"HHRCBuild", "HHRCHandover"} <= set(REGISTERED_ENVS)


def test_deterministic_reset_keeps_the_layout_generator_untouched():
    """A deterministic reset (robosuite's, e.g. for replaying states) samples no layout: the next
    random reset gives the layout a twin env gives without it."""
    a = robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=5)
    b = robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=5)
    try:
        assert np.allclose(a.reset()["blocks_pos"], b.reset()["blocks_pos"])
        a.deterministic_reset = True
        p1 = a.reset()["blocks_pos"]
        p2 = a.reset()["blocks_pos"]
        assert np.allclose(p1, p2)
        a.deterministic_reset = False
        assert np.allclose(a.reset()["blocks_pos"], b.reset()["blocks_pos"])
    finally:
        a.close()
        b.close()


def corner_sampler(rng):
    return UniformRandomSampler(
        name="corner", x_range=[-0.26, -0.16], y_range=[0.10, 0.30], rotation=0.0,
        ensure_object_boundary_in_range=False, ensure_valid_placement=True,
        reference_pos=(0.0, 0.0, 0.8), z_offset=0.002, rng=rng,
    )


@pytest.mark.parametrize("name, kwargs", [("HHRCHandover", {}), ("HHRCBuild", {"task": tiny_task()})])
def test_placement_initializer_is_used(name, kwargs):
    env = robosuite.make(name, robots="Panda", seed=0, placement_initializer=corner_sampler(np.random.default_rng(1)),
                         **kwargs)
    try:
        for _ in range(2):
            env.reset()
            xy = env.blocks_pos()[:, :2]
            assert np.all((xy[:, 0] >= -0.261) & (xy[:, 0] <= -0.159) & (xy[:, 1] >= 0.099) & (xy[:, 1] <= 0.301)), xy
    finally:
        env.close()


def test_build_reward_is_read_from_the_state():
    """The step that resolves a game step pays its Eq. (1) reward; asking again gives the same
    (no side effect); the next step pays nothing."""
    env = robosuite.make("HHRCBuild", robots="Panda", task=tiny_task(), seed=3)
    try:
        env.reset()
        i = env.block_colors.index("red")
        assert pick(env, env.scene.block_pos(i), obj=env.blocks[i]).success
        r = hand_over(env, env.handover_target(), obj=env.blocks[i], yaw=env.handover_yaw(),
                      received=lambda: len(env.game_log) > 0)
        assert r.success and len(env.game_log) == 1
        reward, event, block = env.game_log[0]
        assert event.outcome_name == "refused" and reward == -1.0
        assert env.reward() == reward and env.reward() == reward
        hold = np.zeros(env.action_dim)
        hold[-1] = -1.0
        _, r_next, _, _ = env.step(hold)
        assert r_next == 0.0
    finally:
        env.close()


def test_unknown_robot_is_a_clear_error_at_construction():
    with pytest.raises(ValueError, match=r"NoSuchBot.*Panda"):
        gym.make("hhrc/Build-v0", robot="NoSuchBot")
    with pytest.raises(ValueError, match=r"NoSuchBot.*Panda"):
        robosuite.make("HHRCBuild", robots="NoSuchBot")
