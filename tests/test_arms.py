"""The primitives on every single-arm robot robosuite 1.5.2 ships, with its default gripper (real
MuJoCo, robosuite's own tasks). Fast: one Lift pick per arm, the model fixes, the width check and
``blocked``; slow (``-m slow``): Stack, PickPlaceCan, NutAssemblySquare and HHRCHandover per arm."""

import numpy as np
import pytest
import robosuite

from hhrc_suite.controllers import (
    ArmHandle, apply_model_fixes, can_grasp, gripper_spec, hand_over, pad_gap, pick, place, reach, retreat, self_contacts,
)

ARMS = ["Panda", "Sawyer", "IIWA", "Jaco", "Kinova3", "UR5e"]


def _make(task, robot, seed=0, **kw):
    env = robosuite.make(task, robots=robot, has_renderer=False, has_offscreen_renderer=False,
                         use_camera_obs=False, seed=seed, **kw)
    apply_model_fixes(env)
    env.reset()
    return env


@pytest.mark.parametrize("robot", ARMS)
def test_pick_lift_cube(robot):
    env = _make("Lift", robot, seed=1)
    try:
        res = pick(env, env.sim.data.body_xpos[env.cube_body_id], obj=env.cube)
        assert res.success and env._check_success(), res
        assert env._check_grasp(gripper=env.robots[0].gripper, object_geoms=env.cube)
    finally:
        env.close()


def test_model_fixes_remove_the_known_self_contacts():
    env = robosuite.make("Lift", robots="Sawyer", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False)
    assert ("robot0_right_arm_base_link", "robot0_right_l0") in self_contacts(env)
    pairs = apply_model_fixes(env)
    assert ("robot0_right_arm_base_link", "robot0_right_l0") in pairs
    env.reset()  # kept on hard resets
    assert self_contacts(env) == []
    assert apply_model_fixes(env) == pairs  # idempotent
    env.close()
    env = robosuite.make("Lift", robots="Kinova3", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False)
    before = gripper_spec(env).closed_width
    apply_model_fixes(env)
    env.reset()
    after = gripper_spec(env).closed_width
    assert before > 0.02 and after < 0.01, (before, after)  # stuck open (pad centers 61 mm apart) before
    env.close()


def test_width_check_and_blocked():
    env = _make("Lift", "Panda", seed=2)
    try:
        cube = env.sim.data.body_xpos[env.cube_body_id].copy()
        fit = can_grasp(env, obj=env.cube)
        assert fit.ok and fit.closed_width < fit.width < fit.open_width, fit
        wide = can_grasp(env, geoms=["table_collision"], target_pos=cube)
        assert not wide.ok and "opens" in wide.why
        res = pick(env, cube, geoms=["table_collision"], body="table")
        assert res.reason == "grasp_failed" and res.steps == 0 and "opens" in res.info["why"]
        # into the table: the servo stops early and names the contact
        r = reach(env, cube - np.array([0.0, 0.0, 0.2]), max_steps=80)
        assert r.reason == "blocked" and r.steps < 80, r
        assert any("table" in other for _, other in r.info["contacts"])
    finally:
        env.close()


def test_width_check_reads_mesh_vertices_and_the_widest_opening():
    """PickPlaceCan's can is a 50 mm cylinder (a mesh): its bounding box measured it 57 mm across at a 30 deg
    yaw, wider than the Jaco's usual 58 mm opening less the margin, and ``pick`` refused it. The Jaco's
    fingers also open far wider than the usual opening (25 steps of "open" from the reset command) once
    "open" is kept on: its command ramps 0.01 a step to the actuators' range end (about 95 mm)."""
    env = _make("PickPlaceCan", "Jaco", seed=3)
    try:
        can = env.objects[env.object_id]
        for yaw in (0.0, 0.5, np.pi / 4):
            fit = can_grasp(env, obj=can, yaw=yaw)
            assert fit.ok and abs(fit.width - 0.050) < 0.002, fit
        spec = gripper_spec(env)
        assert spec.wide_width > spec.open_width + 0.03 and fit.open_width == spec.wide_width, spec
    finally:
        env.close()
    env = _make("Lift", "Panda", seed=2)
    try:
        spec = gripper_spec(env)  # a gripper without a slow ramp opens fully in the usual opening
        assert abs(spec.wide_width - spec.open_width) < 0.002, spec
    finally:
        env.close()


def test_close_budget_counts_the_extra_opening_of_a_slow_ramp():
    """The Jaco's command ramps 0.01 a step: with "open" kept on (a long approach, a half turn of the
    wrist) its fingers open on past the opening its closing time was measured from, and a close within
    that time + 10 steps ran out (`grasp_failed`, Stack seed 12 layout 11). The budget counts the ramp's
    extra steps (read from the gripper's own command ramp), so the pick holds; a gripper whose command is
    at its end within the usual opening (the Panda) gets none."""
    from hhrc_suite.controllers.gripper_model import extra_close_steps
    from hhrc_suite.controllers.primitives import ArmHandle, rot_error

    for robot, extra in (("Jaco", 75), ("Panda", 0)):
        env = _make("Lift", robot, seed=1)
        try:
            h, spec = ArmHandle(env), gripper_spec(env)
            assert extra_close_steps(env) == 0
            p0, m0 = h.eef_pos, h.eef_mat
            for _ in range(spec.wide_steps + 5):
                env.step(h.action(p0 - h.eef_pos, rot_error(m0, h.eef_mat), -1.0))
            assert extra_close_steps(env) == extra
            res = pick(env, env.sim.data.body_xpos[env.cube_body_id], obj=env.cube)
            assert res.success and env._check_success(), res
            assert res.info["phase_steps"]["close"] <= spec.close_steps + 10 + extra, res.info
        finally:
            env.close()


def _step_response(env, steps: int = 4) -> float:
    """Share of a fixed 3 cm goal step along +x the grip site covers in ``steps`` control steps."""
    from hhrc_suite.controllers.primitives import ArmHandle, rot_error

    h = ArmHandle(env)
    p0, m0 = h.eef_pos, h.eef_mat
    goal = p0 + np.array([0.03, 0.0, 0.0])
    for _ in range(steps):
        env.step(h.action(goal - h.eef_pos, rot_error(m0, h.eef_mat), -1.0))
    return float((h.eef_pos - p0)[0] / 0.03)


def test_primitives_run_the_osc_coupled_and_restore_it():
    """robosuite's default OSC scales force and torque apart (uncouple_pos_ori): the IIWA's grip site,
    far from its wrist, then covers under half of a 3 cm step in 4 control steps, where a critically
    damped kp=150 covers 70%. Coupled, it does; a primitive runs it so and gives the setting back."""
    env = _make("Lift", "IIWA", seed=1)
    try:
        c = env.robots[0].part_controllers["right"]
        assert c.uncoupling  # robosuite's default
        slow = _step_response(env)
        env.reset()  # a hard reset makes new controllers
        c = env.robots[0].part_controllers["right"]
        seen = []
        here = np.array(env.sim.data.site_xpos[env.robots[0].eef_site_id["right"]])
        reach(env, here + np.array([0.0, 0.0, 0.03]), max_steps=3, pos_tol=1e-4, on_step=lambda o: seen.append(c.uncoupling))
        assert seen and not any(seen) and c.uncoupling, seen
        env.reset()
        env.robots[0].part_controllers["right"].uncoupling = False
        fast = _step_response(env)
        assert slow < 0.5 < 0.65 < fast, (slow, fast)
    finally:
        env.close()


# ---- slow: the full sweep ---------------------------------------------------------------------


def test_a_grasp_out_of_joint_range_top_down_is_pitched_and_a_top_down_reach_fails_fast():
    """HHRCHandover, IIWA, seed 0: the block lies 36 cm from the base; top-down over it the elbow would
    fold past its -2.09 rad limit (the wrist stands 33 cm above the grip site). ``pick`` finds that from
    the joint ranges and pitches the grasp about the closing axis; ``hand_over`` carries the block level.
    A top-down ``reach`` to the same point stops as ``blocked`` at the joint limit, fast."""
    import hhrc_suite  # noqa: F401  (registers HHRCHandover)

    env = robosuite.make("HHRCHandover", robots="IIWA", seed=0)
    try:
        apply_model_fixes(env)
        env.reset()
        block = env.scene.block_pos(0).copy()
        start = env.sim.get_state()
        r = reach(env, block + np.array([0.0, 0.0, 0.1]), max_steps=80)
        assert r.reason == "blocked" and r.info["joint_limit"] and r.steps <= 40, r
        env.sim.set_state(start)
        env.sim.forward()
        res = pick(env, block, obj=env.block)
        assert res.success and res.info.get("tilt"), res
        res = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
        assert res.success and env._check_success(), res
        # the pitched gripper rises as it is (turned upright beside the block, its fingers swept through it)
        h = ArmHandle(env)
        before = float(-h.eef_mat[2, h.approach_axis()])
        r = retreat(env, height=0.05)
        after = float(-h.eef_mat[2, h.approach_axis()])
        assert r.success and after < np.cos(np.deg2rad(7.5)) and abs(after - before) < 0.02, (before, after)
    finally:
        env.close()


def test_fingers_that_open_far_wider_than_the_object_open_only_as_far_as_needed():
    """The IIWA's Robotiq140 opens 125 mm; over HHRCHandover's 45 mm block ``pick`` opens it only to the
    measured held gap that leaves about 15 mm a side (its open tips had tipped a neighbour 8 cm away).
    The Panda (78 mm) opens fully as before."""
    import hhrc_suite  # noqa: F401  (registers HHRCHandover)

    for robot, shaped in (("IIWA", True), ("Panda", False)):
        env = robosuite.make("HHRCHandover", robots=robot, seed=0)
        try:
            apply_model_fixes(env)
            env.reset()
            spec, width = gripper_spec(env), 0.045
            gaps = []
            res = pick(env, env.scene.block_pos(0), obj=env.block,
                       on_step=lambda _o: gaps.append(pad_gap(env)))
            assert res.success, (robot, res)
            if shaped:
                g = res.info["preshape_gap"]
                assert width + 0.02 <= g <= spec.open_width - 0.02, (g, spec.open_width)
                assert max(gaps[len(gaps) // 3:]) <= g + 0.01, (g, max(gaps))  # it stays narrow down to the grasp
            else:
                assert "preshape_gap" not in res.info and max(gaps) >= spec.open_width - 0.003, (robot, max(gaps))
        finally:
            env.close()


def test_force_limited_fingers_do_not_squeeze_the_block_out_in_a_hand_over():
    """HHRCHandover, Jaco, seed 0: its three force-limited fingers keep closing on a held cube and
    used to squeeze it 2-3 cm down out of the grip on the way to h1 (then ``grasp_slipped`` or a tilted
    landing). Holding the command once they creep keeps the block where it sat in the grip."""
    import hhrc_suite  # noqa: F401  (registers HHRCHandover)
    from hhrc_suite.controllers.primitives import ArmHandle

    env = robosuite.make("HHRCHandover", robots="Jaco", seed=0)
    try:
        apply_model_fixes(env)
        env.reset()
        assert pick(env, env.scene.block_pos(0), obj=env.block).success
        h = ArmHandle(env)

        def rel():
            return h.eef_mat.T @ (env.scene.block_pos(0) - h.eef_pos)

        start, seen = rel(), []
        res = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success,
                        on_step=lambda o: seen.append(np.linalg.norm(rel() - start) if env._check_grasp(
                            gripper=env.robots[0].gripper, object_geoms=env.block) else 0.0))
        assert res.success and env._check_success(), res
        ps = res.info["phase_steps"]
        carry = seen[: ps["rise"] + ps["transfer"] + ps["lower"]]  # not the release: the block leaves the grip there
        assert carry and max(carry) < 0.015, max(carry)  # LOST_SHIFT (without the hold: not_upright here)
    finally:
        env.close()


def test_weak_fingers_squeeze_before_lifting():
    """HHRCHandover, Jaco, seed 1, layout 35. The Jaco's three fingers are force limited (0.3 Nm) and ramp
    slowly: its close used to end as soon as both sides touched, one finger pushing 40% of its limit and the
    others 10-25%, and here the cube slid out of the fingers in the first steps of the rise
    (hand_over:grasp_slipped). Squeezed until a finger pushes at its limit, it stays in the grip."""
    import hhrc_suite  # noqa: F401  (registers HHRCHandover)

    env = robosuite.make("HHRCHandover", robots="Jaco", seed=1)
    try:
        apply_model_fixes(env)
        for _ in range(36):  # layout 35 of bench_arms --seed 1 (arms_v3_jaco_s1.json); a restored state did not fail
            env.reset()
        res = pick(env, env.scene.block_pos(0), obj=env.block)
        assert res.success, res
        res = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
        assert res.success and env._check_success(), res
    finally:
        env.close()


@pytest.mark.slow
def test_jaco_lowering_does_not_swing_on_clipped_wrist_torques():
    """Lift, Jaco, seed 6, layout 81 (bench_arms --seed 6, arms_v6_s6_jaco_lift_stack.json: pick:timeout).
    After a fast approach the OSC asked the 6.8 Nm wrist for up to 65 Nm; clipped, the torques swung the
    long-fingered grip site between 9-11 cm short of and 10 cm past its target in x (no contact) for as long as
    the servo ran. Scaled down to what the joints have while it goes away, the lowering takes a few steps."""
    env = robosuite.make("Lift", robots="Jaco", seed=6, has_renderer=False, has_offscreen_renderer=False,
                         use_camera_obs=False)
    try:
        apply_model_fixes(env)
        for _ in range(82):
            env.reset()
        res = pick(env, env.sim.data.body_xpos[env.cube_body_id], obj=env.cube)
        assert res.success and env._check_success(), res
        assert res.info["phase_steps"]["lower"] < 16, res.info
    finally:
        env.close()


def stack_a_on_b(env) -> None:
    """Stack's task with the primitives: pick cube A, place it 4.5 cm over cube B's center, retreat, and
    robosuite counts it stacked."""
    res = pick(env, env.sim.data.body_xpos[env.cubeA_body_id], obj=env.cubeA)
    assert res.success, res
    target = env.sim.data.body_xpos[env.cubeB_body_id] + np.array([0.0, 0.0, 0.045])
    res = place(env, target, obj=env.cubeA)
    assert res.success, res
    assert retreat(env).success
    for _ in range(3):
        env.step(np.zeros(env.action_dim))
    assert env._check_success()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ARMS)
def test_stack(robot):
    env = _make("Stack", robot, seed=5)
    try:
        stack_a_on_b(env)
    finally:
        env.close()


@pytest.mark.slow
def test_jaco_stack_grasp_turns_its_index_finger_off_the_neighbour():
    """Stack, Jaco, seed 11, layout 22 (the 23rd reset): cube B 7.3 cm from cube A; at the grasp yaw the
    open fingers keep room along the closing axis, but the index finger (22 mm off that axis) came down on
    cube B (``pick:blocked``). ``clear_yaw`` now checks the open gripper's shape and turns half a turn."""
    env = _make("Stack", "Jaco", seed=11)
    try:
        for _ in range(22):
            env.reset()
        stack_a_on_b(env)
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ARMS)
def test_pick_place_can(robot):
    """robosuite's PickPlaceCan: the can into its quadrant of bin2. robosuite counts it there only with the
    grip site more than 4.2 cm from the can (``r_reach < 0.6`` in ``_check_success``), so the robot retreats
    first (as in Stack): this test used to check right after the release, with the gripper still round the
    can, and failed for arms that had put it in."""
    env = _make("PickPlaceCan", robot, seed=3)
    try:
        can = env.objects[env.object_id]
        bid = env.obj_body_id[can.name]
        assert pick(env, env.sim.data.body_xpos[bid], obj=can, lift_height=0.15).success
        target = np.array(env.target_bin_placements[env.object_id]) + np.array([0.0, 0.0, 0.06])
        res = place(env, target, obj=can, clearance=0.1, upright_tol=None)
        assert res.success, res
        assert retreat(env).success
        for _ in range(3):
            env.step(np.zeros(env.action_dim))
        assert env._check_success()
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ARMS)
def test_nut_assembly_pick(robot):
    env = _make("NutAssemblySquare", robot, seed=4)
    try:
        nut = env.nuts[0]
        for _ in range(10):  # the nut is placed above the table and falls at the first steps
            env.step(np.zeros(env.action_dim))
        handle = env.sim.data.site_xpos[env.sim.model.site_name2id(nut.important_sites["handle"])]
        res = pick(env, handle, obj=nut, yaw=None)
        assert res.success, res
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("robot", ARMS)
def test_handover(robot):
    import hhrc_suite  # noqa: F401  (registers HHRCHandover)

    env = robosuite.make("HHRCHandover", robots=robot, seed=0)
    apply_model_fixes(env)
    try:
        for _ in range(3):
            env.reset()
            assert pick(env, env.scene.block_pos(0), obj=env.block).success
            res = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
            assert res.success and env._check_success(), res
    finally:
        env.close()


def test_joint_path_gap_sees_what_a_joint_space_move_sweeps_through():
    """``joint_path_gap``: the gripper's smallest distance to given geoms along a straight joint-space
    path, on the compiled model (the live sim untouched): a path down onto the cube reaches it, staying
    put over it does not (capped at ``distmax``)."""
    from hhrc_suite.controllers import joint_path_gap
    from hhrc_suite.controllers.reachability import ReachCheck

    env = _make("Lift", "Panda", seed=1)
    try:
        h = ArmHandle(env)
        cube = [env.sim.model.geom_name2id(g) for g in env.cube.contact_geoms]
        q_now = np.array(env.sim.data.qpos[h.robot._ref_joint_pos_indexes])
        qpos = np.array(env.sim.data.qpos)
        assert joint_path_gap(h, q_now, cube, distmax=0.05) == 0.05
        ok, q_down = ReachCheck(h).solve(env.sim.data.body_xpos[env.cube_body_id], h.top_down(None))
        assert ok
        assert joint_path_gap(h, q_down, cube) <= 0.0
        assert np.array_equal(env.sim.data.qpos, qpos)
    finally:
        env.close()


def _iiwa_pitched_hand_over(monkeypatch, seed: int, layout: int):
    """HHRCHandover with the IIWA, env ``seed``'s layout ``layout`` (0-based, as bench_arms counts them):
    a pitched pick, then the hand-over, both asserted to succeed; returns the hand-over's result.
    The scenes were found with h1's rigid mitten (before 691bd64 made fingers that move the default); with the
    fingered hand layout 184's pick is no longer pitched, so the scene these tests need does not arise: the
    mitten is pinned here (``hand_fingers.FINGERS``), the arm's behaviour under test is the gripper's."""
    import hhrc_suite  # noqa: F401  (registers HHRCHandover)
    from hhrc_suite.models import hand_fingers

    monkeypatch.setattr(hand_fingers, "FINGERS", False)
    env = robosuite.make("HHRCHandover", robots="IIWA", seed=seed)
    try:
        apply_model_fixes(env)
        for _ in range(layout + 1):
            env.reset()
        res = pick(env, env.scene.block_pos(0), obj=env.block)
        assert res.success and res.info.get("tilt"), res
        res = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
        assert res.success and env._check_success(), res
        return res
    finally:
        env.close()


def test_a_pitched_hand_over_releases_when_a_fingertip_stops_on_the_palm(monkeypatch):
    """HHRCHandover, IIWA, seed 6, layout 36: the grasp is pitched 10 deg, so the block is lowered onto
    h1's palm before the fingers open; the lower fingertip meets the palm with the block 6-7 mm above it
    (just outside ``pos_tol``). The arm stopped on that touch with the block over the palm: it releases
    (it pressed there until ``hand_over:timeout``, 50 lowering steps)."""
    res = _iiwa_pitched_hand_over(monkeypatch, seed=6, layout=36)
    assert res.info["phase_steps"]["lower"] < 20, res.info


@pytest.mark.slow
def test_a_pitched_release_rises_off_a_fingertip_pressed_into_the_palm(monkeypatch):
    """HHRCHandover, IIWA, seed 6, layout 184: pitched 20 deg, the block lowered onto h1's palm with the
    lower fingertip 3.3 mm into the palm; opening with the tip pinned there, the Robotiq140's linkage
    pulled the gripper 6 cm down round the block and tipped it (hand_over:not_upright). The gripper first
    rises off the palm (``unpin``), then opens: the block stays upright on the palm."""
    res = _iiwa_pitched_hand_over(monkeypatch, seed=6, layout=184)
    assert res.info["phase_steps"].get("unpin", 0) >= 1, res.info


@pytest.mark.slow
def test_jaco_hand_over_opens_where_the_lowering_stopped():
    """HHRCHandover, Jaco, seed 12, layout 3 (bench_arms --seed 12, arms_v10_s12_handover.json:
    ``hand_over:not_upright``; seed 12 has since been used to diagnose it). The cube, turned and pushed up
    in the weak three-finger grip, reached h1's palm with the grip site 17 mm below the goal set at the
    carry's start; going there to open, the fingers dragged it 19 mm onto h1's wrist (12 deg). The gripper
    now opens where the lowering stopped, and the cube stays upright on the palm."""
    import hhrc_suite  # noqa: F401  (registers HHRCHandover)

    env = robosuite.make("HHRCHandover", robots="Jaco", seed=12)
    try:
        apply_model_fixes(env)
        for _ in range(4):
            env.reset()
        res = pick(env, env.scene.block_pos(0), obj=env.block)
        assert res.success, res
        res = hand_over(env, env.handover_target(), obj=env.block, yaw=env.handover_yaw(), received=env._check_success)
        assert res.success and env._check_success(), res
        assert res.info.get("opened_off_goal", 0.0) > 0.01, res.info
    finally:
        env.close()


def _iiwa_build_oracle_primitives(seed: int, steps: int) -> list:
    """hhrc/Build-v0 with the IIWA on bench_arms' task 0 of ``seed`` (of hhrc-v1's distribution, where these
    cases were found: the default is hhrc-v2's since ddabe4b, and on its seed-7 task 0 the fourth step has no
    ``over_home``), the oracle for ``steps`` decisions, each asserted free of physical failures; returns
    each step's ``info["physics"]["primitives"]``."""
    import gymnasium as gym

    import hhrc_suite  # noqa: F401
    from hhrc_suite.tasks.distribution import TaskDistribution
    from hhrc_suite.tasks.policies import OraclePolicy

    task = TaskDistribution.named("hhrc-v1").sample(np.random.default_rng(seed))
    env = gym.make("hhrc/Build-v0", task=task, robot="IIWA")
    try:
        o, info = env.reset(seed=seed)
        policy, rng = OraclePolicy(), np.random.default_rng(seed)
        policy.reset()
        prims = []
        for _ in range(steps):
            o, r, term, trunc, info = env.step(int(policy.act(o, info["action_mask"], rng, game=env.unwrapped.game)))
            assert not info["physics"]["failures"], info["physics"]["failures"]
            prims.append(info["physics"]["primitives"])
        return prims
    finally:
        env.close()


@pytest.mark.slow
def test_build_iiwa_way_home_does_not_hook_h1s_fingers():
    """hhrc/Build-v0, IIWA, bench_arms' task 0 of seed 7, oracle: after the fourth hand-over (refused) the
    straight joint-space way home took the open Robotiq140's fingertip through h1's middle finger; the
    bent linkage sprang back at 52 rad/s during h1's put-down (unstable). ``joint_path_gap`` is checked
    against h1's hand too, and the arm goes up and over home first."""
    prims = _iiwa_build_oracle_primitives(seed=7, steps=4)
    assert prims[-1]["over_home"]["reason"] == "ok", prims[-1]


@pytest.mark.slow
def test_build_iiwa_goes_over_home_when_the_joint_way_home_sweeps_the_handed_block():
    """hhrc/Build-v0, IIWA, bench_arms' task 0 of seed 4, oracle: after the second hand-over the straight
    joint-space way home (the IIWA's home is lower than h1's palm) brought the open Robotiq140 down onto
    the block in h1's palm and tipped it 45 deg; h2 then set it 2 cm off its slot (placed_off_slot).
    ``joint_path_gap`` sees that from the model, and the arm goes up and over home first. After the first
    hand-over the straight way home clears the block but passes 7.9 mm into h1's middle finger (the right
    finger pad at half way, ``h1_middle1``): since 55a8dea the check sees h1's hand too (the seed-7 hook,
    below), so that way home goes over home as well (this test asserted the first one went straight when
    only the block was checked)."""
    prims = _iiwa_build_oracle_primitives(seed=4, steps=2)
    assert all(p.get("over_home", {}).get("reason") == "ok" for p in prims), prims
