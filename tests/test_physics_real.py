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
