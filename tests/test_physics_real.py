"""The physics body, real: failures never pay, bodies that collide, safety events, contact handovers."""

import gymnasium as gym
import numpy as np

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.tasks.policies import OraclePolicy
from hhrc_suite.tasks.spec import H1Profile, Need, Subgoal, TaskSpec

OUT_OF_REACH = (0.25, -0.45)  # on the table, beyond the robot's reach (layout.REACH_Y) and away from h1


def spare_task() -> TaskSpec:
    """Three blocks, two sub-goals, a spare red that no sub-goal needs."""
    return TaskSpec(
        "spare", {"red": 2, "blue": 1},
        (Subgoal("base", (Need(("blue",), 1),)), Subgoal("top", (Need(("red",), 1),))),
        ("base", "top"), 8, H1Profile(0.0, 0.0),
    )


def test_forced_truncation_never_scores_above_the_symbolic_episode():
    """A block knocked out of reach ends the physics episode; with the rest of the horizon charged,
    its return is never above the symbolic episode with the same draws played on to its end."""
    task, seed = spare_task(), 0
    phys = gym.make("hhrc/Build-v0", task=task)
    sym = gym.make("hhrc/BuildSymbolic-v0", task=task)
    try:
        o, info = phys.reset(seed=seed)
        sym.reset(seed=seed)
        policy, rng = OraclePolicy(), np.random.default_rng(0)
        policy.reset()
        a = policy.act(o, info["action_mask"], rng, game=phys.unwrapped.game)
        o, r, term, trunc, info = phys.step(a)
        _, r2, _, _, _ = sym.step(a)
        assert r == r2 and not trunc and info["outcome"] == "placed"
        # knock a robot-side red block out of the robot's reach (the spare or the one still needed)
        e = phys.unwrapped.sim_env
        j = int(np.flatnonzero((e.block_state == ROBOT_SIDE) & (e.block_color_ids == e.block_color_ids[
            e.block_colors.index("red")]))[0])
        q = e.sim.data.get_joint_qpos(e.blocks[j].joints[0]).copy()
        q[:3] = [OUT_OF_REACH[0], OUT_OF_REACH[1], q[2]]
        e.sim.data.set_joint_qpos(e.blocks[j].joints[0], q)
        e.sim.forward()
        o, r, term, trunc, info = phys.step(8)  # WAIT: nothing moves; the failure is seen at the step's end
        assert trunc and not term and info["physical_failure"].startswith("block_out_of_reach")
        assert info["truncation_charge"] < 0
        phys_return = info["episode_return"]
        _, r2, _, _, info2 = sym.step(8)
        assert r == r2 + info["truncation_charge"]
        sym_game = sym.unwrapped.game
        done = False
        while not done:
            a = policy.act(None, sym_game.legal_mask(), rng, game=sym_game)
            _, _, term2, trunc2, info2 = sym.step(a)
            done = term2 or trunc2
        assert phys_return <= info2["episode_return"], (phys_return, info2["episode_return"])
    finally:
        phys.close()
        sym.close()


def test_human_robot_contact_is_a_safety_event_with_its_force():
    import robosuite

    from hhrc_suite.controllers import ArmHandle

    env = robosuite.make("HHRCBuild", robots="Panda", task=spare_task(), seed=0)
    try:
        env.reset()
        hold = np.zeros(env.action_dim)
        _, _, _, info = env.step(hold)
        assert info["safety_events"] == [] and env.safety_events == []
        eef = ArmHandle(env).eef_pos
        env.h1.teleport(eef + np.array([0.0, 0.0, -0.005]), env.h1.target_quat)  # palm between the fingers
        env.sim.forward()  # contacts and their forces, as after a physics step
        events, deepest = env.contact_monitor.scan()
        assert events and all(ev["hand"] == "h1" and ev["robot_geom"] for ev in events), events
        assert max(ev["force_n"] for ev in events) > 0 and deepest > 0
    finally:
        env.close()


def test_every_change_of_holder_touches_and_no_weld_holds_across_a_gap():
    """An oracle episode of a two-block task: robot -> h1 and h1 -> h2 for each block, each with the
    receiving hand touching the block (distance <= 0) and pressing on it; no control step with a
    block welded to a hand it does not touch; no human-robot contact."""
    task = TaskSpec(
        "tiny", {"red": 1, "blue": 1},
        (Subgoal("base", (Need(("red",), 1),)), Subgoal("top", (Need(("blue",), 1),))),
        ("top", "base"), 6, H1Profile(0.0, 0.0),
    )
    env = gym.make("hhrc/Build-v0", task=task)
    try:
        o, info = env.reset(seed=0)
        policy, rng = OraclePolicy(), np.random.default_rng(0)
        policy.reset()
        term = trunc = False
        while not (term or trunc):
            o, r, term, trunc, info = env.step(policy.act(o, info["action_mask"], rng, game=env.unwrapped.game))
        e = env.unwrapped.sim_env
        assert term and e.physical_failures == []
        moves = [(t["from"], t["to"]) for t in e.transfers]
        assert moves.count(("robot", "h1")) == 2 and moves.count(("h1", "h2")) == 2, moves
        assert all(t["gap_m"] <= 0.0 and t["force_n"] > 0.0 for t in e.transfers), e.transfers
        assert e.weld_log["steps"] > 0 and e.weld_log["no_contact"] == 0
        assert e.safety_events == []
        assert e.subgoals_built() == [1, 1]
        hold = np.zeros(e.action_dim)
        hold[-1] = -1.0
        for _ in range(e.control_freq):  # 1 s of sim time: the parts still stand
            e.step(hold)
        assert e.parts_standing() == [True, True]
    finally:
        env.close()
