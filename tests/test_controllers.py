"""OSC primitives on robosuite's own environments (real physics, no mocks)."""

import numpy as np
import pytest
import robosuite
from robosuite.controllers import load_composite_controller_config

import hhrc_suite.controllers.primitives as P
from hhrc_suite.controllers import PrimitiveResult, fold_yaw, pick, reach, retreat


def _make(name, **kw):
    return robosuite.make(
        name, robots="Panda", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, **kw
    )


@pytest.fixture(scope="module")
def lift_env():
    env = _make("Lift", seed=3)
    yield env
    env.close()


def test_fold_yaw():
    assert fold_yaw(0.0, np.pi / 2) == pytest.approx(np.pi / 2)
    assert fold_yaw(0.1, np.pi / 2) == pytest.approx(np.pi / 2 + 0.1)
    assert fold_yaw(-0.7, np.pi / 2) == pytest.approx(np.pi / 2 - 0.7)
    for y in np.linspace(-4, 4, 17):
        f = fold_yaw(y, 1.0)
        assert abs(f - 1.0) <= np.pi / 4 + 1e-9
        assert np.isclose(np.cos(4 * (f - y)), 1.0)


def test_pick_lift_cube(lift_env):
    env = lift_env
    env.reset()
    steps_seen = []
    cube_z0 = env.sim.data.body_xpos[env.cube_body_id][2]
    res = pick(env, env.sim.data.body_xpos[env.cube_body_id], obj=env.cube, on_step=lambda obs: steps_seen.append(1))
    assert isinstance(res, PrimitiveResult)
    assert res.success and res.reason == "ok", res
    assert res.steps == len(steps_seen) <= 70
    assert env._check_grasp(gripper=env.robots[0].gripper, object_geoms=env.cube)
    assert env.sim.data.body_xpos[env.cube_body_id][2] > cube_z0 + 0.04
    assert env._check_success()
    up = retreat(env, height=0.05, grip=1.0)
    assert up.success and env._check_grasp(gripper=env.robots[0].gripper, object_geoms=env.cube)


def test_grasping_agrees_with_robosuites_check_grasp_every_step(lift_env):
    """controllers.grasping (public, on sim contacts) is robosuite's ``_check_grasp`` for one gripper, step by step."""
    from hhrc_suite.controllers import grasping

    env = lift_env
    env.reset()
    grippers, seen = env.robots[0].gripper, []  # {arm: GripperModel}

    def both(_obs):
        for gripper in (grippers, grippers["right"]):
            for geoms in (env.cube, env.cube.contact_geoms, env.cube.contact_geoms[0]):
                seen.append((grasping(env.sim, gripper, geoms), env._check_grasp(gripper=gripper, object_geoms=geoms)))

    assert pick(env, env.sim.data.body_xpos[env.cube_body_id], obj=env.cube, on_step=both).success
    assert all(a == b for a, b in seen) and {a for a, _ in seen} == {True, False}


def test_reach_and_budget(lift_env):
    env = lift_env
    env.reset()
    eef = env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]].copy()
    res = reach(env, eef + np.array([0.05, 0.05, 0.05]), max_steps=40)
    assert res.success, res
    far = reach(env, eef + np.array([0.0, 0.0, 0.3]), max_steps=2)
    assert not far.success and far.reason == "timeout" and far.steps == 2
    with pytest.raises(ValueError):
        reach(env, eef, max_steps=0)


def test_pick_nothing_reports_grasp_failed(lift_env):
    env = lift_env
    env.reset()
    cube = env.sim.data.body_xpos[env.cube_body_id]
    res = pick(env, cube + np.array([0.0, 0.12, 0.0]), obj=env.cube, yaw=np.pi / 2)
    assert not res.success and res.reason == "grasp_failed"


def test_rejects_non_osc_controller():
    cfg = load_composite_controller_config(robot="Panda")
    cfg["body_parts"]["right"]["type"] = "JOINT_POSITION"
    env = _make("Lift", controller_configs=cfg)
    env.reset()
    with pytest.raises(TypeError, match="OSC_POSE"):
        reach(env, np.zeros(3))
    env.close()


def test_stack_cubeA_on_cubeB():
    from test_arms import stack_a_on_b  # tests/ is on sys.path (pytest prepend mode); the slow sweep's body

    env = _make("Stack", seed=5)
    env.reset()
    try:
        stack_a_on_b(env)
    finally:
        env.close()


def test_public_names_kept():
    import hhrc_suite.controllers as C

    for name in ("reach", "pick", "place", "hand_over", "retreat", "PrimitiveResult", "ArmHandle", "fold_yaw",
                 "object_yaw", "REASONS", "OK", "TIMEOUT", "GRASP_FAILED", "GRASP_SLIPPED", "BLOCK_DROPPED",
                 "NOT_UPRIGHT", "UNSTABLE", "BLOCKED", "apply_model_fixes", "can_grasp"):
        assert hasattr(C, name), name
        assert name in C.__all__
    for name in ("reach", "pick", "place", "hand_over", "retreat", "PrimitiveResult", "ArmHandle", "fold_yaw", "object_yaw"):
        assert getattr(P, name) is getattr(C, name)
    assert "blocked" in C.REASONS


def test_closing_on_nothing_stops_when_the_fingers_stop(lift_env):
    env = lift_env
    env.reset()
    spec = P.ArmHandle(env).spec
    cube = env.sim.data.body_xpos[env.cube_body_id]
    res = pick(env, cube + np.array([0.0, 0.12, 0.0]), obj=env.cube, yaw=np.pi / 2, close_steps=100)
    assert res.reason == "grasp_failed"
    # ended by the fingers stopping (about the measured closing time), not by the 100-step budget
    assert res.info["phase_steps"]["close"] <= spec.close_steps + 5, (res.info, spec)


def test_stall_rule_spares_a_wrist_still_turning():
    """hhrc/Build-v0 near h1 (two-towers, seed 0, 5th pick): over the block at a high clearance the wrist
    turns 1 rad while the turn swings the grip site 5 to 53 mm off its target. Position alone made no
    progress over the 16-step window (the 4af311d rule ended that approach as pick:timeout); the turn
    did, so it is no stall. The same positions with the orientation stuck are one."""
    from hhrc_suite.controllers.runner import STALL_WINDOW, Runner

    k = 2 * STALL_WINDOW + 1
    errors = list(np.interp(np.arange(k), [0, 4, 8, 12, 16], [0.0536, 0.005, 0.0226, 0.0388, 0.052]))
    turning = list(np.linspace(0.99, 0.049, k))
    assert not Runner.stalled(errors, turning, pos_tol=0.02)
    assert Runner.stalled(errors, [0.049] * k, pos_tol=0.02)
    assert not Runner.stalled(errors[:-1], [0.049] * (k - 1), pos_tol=0.02)  # window not full yet
