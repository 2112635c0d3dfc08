"""The robot keeps its arm and gripper off the humans' hands on its way to a block (issue 10: 0 human-robot
contacts under the oracle), measured in hhrc/Build-v0's physics (no mocks)."""

import gymnasium as gym
import numpy as np
import pytest

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.controllers import ArmHandle
from hhrc_suite.controllers.reachability import cartesian_path_gap
from hhrc_suite.models import hand_fingers
from hhrc_suite.tasks.spec import COLOR_INDEX, H1Profile, Need, Subgoal, TaskSpec

RED = COLOR_INDEX["red"]


def tiny_task() -> TaskSpec:
    """2 blocks; h2 wants red first (the red block is placed: h2 takes it from h1 and builds)."""
    return TaskSpec(
        "keep-clear", {"red": 1, "blue": 1},
        (Subgoal("base", (Need(("red",), 1),)), Subgoal("top", (Need(("blue",), 1),))),
        ("base", "top"), 6, H1Profile(0.0, 0.0),
    )


# (fingers that move, the block's y): the mitten's scene is the recorded episode's; the hand with fingers that
# move (the default since 691bd64) has shorter fingertips, so the block lies 2 cm nearer h1 for the straight
# approach to sweep them again (2.5 mm into them; at the episode's y it misses them by 3.0 mm)
KEEP_CLEAR_SCENES = [(False, -0.303), (True, -0.283)]


@pytest.mark.parametrize("fingers, block_y", KEEP_CLEAR_SCENES, ids=["mitten", "fingers"])
def test_the_pick_approach_goes_over_h1s_waiting_hand_not_through_it(monkeypatch, fingers, block_y):
    """Task seed 5, task 11 (oracle): h1 waited palm up at its hand-over pose and the Panda, going from home
    for a block 12 cm from h1's fingertips (just beyond the 12 cm within which it comes from high above),
    went diagonally down toward it and brought its hand down on h1's ring and little fingers (85-88 N,
    4 control steps). The same block, yaw and poses here: the straight approach would come 1 cm into h1's
    hand (the scratch-IK check the pick uses), so the pick goes over at the height it starts from, and no
    human-robot contact happens during the whole step (pick, hand-over, the humans' act)."""
    monkeypatch.setattr(hand_fingers, "FINGERS", fingers)
    env = gym.make("hhrc/Build-v0", task=tiny_task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        i, j = e.block_colors.index("red"), e.block_colors.index("blue")
        yaw = np.deg2rad(82.8)  # the block's face yaw in that episode (grasp yaw 172.8 deg)
        e.sim.data.set_joint_qpos(e.blocks[i].joints[0], np.r_[-0.08, block_y, 0.8226, np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        e.sim.data.set_joint_qpos(e.blocks[j].joints[0], np.r_[-0.20, 0.15, 0.8226, 1.0, 0, 0, 0])
        e.sim.forward()
        h = ArmHandle(e)
        mat = h.top_down(np.deg2rad(172.8))
        over = np.array([-0.08, block_y, 0.887])  # the approach's point over the block (grip site)
        h1 = [e.sim.model.geom_name2id(g) for g in e.h1.hand_geoms]
        assert cartesian_path_gap(h, [(over, mat)], h1) < 0.0  # the straight way down sweeps h1's fingers
        o, r, term, trunc, info = env.step(RED)
        prims = info["physics"]["primitives"]
        assert prims["block"]["index"] == i
        assert prims["pick"]["reason"] == "ok", prims
        assert info["outcome"] != "none" and info["physical_failure"] is None
        assert e.safety_events == [], e.safety_events[:3]
    finally:
        env.close()


def test_the_pick_descent_that_swings_near_a_wrist_singularity_keeps_the_palm_off_the_block():
    """Task seed 4, task 7 (oracle, the episode's second pick): near a wrist singularity the Panda's grip site
    swung 16-28 mm sideways in three steps of its final descent onto block0 (the joints' torques clipped) and
    its palm came 3.54 mm into the block's top with no human near. The descent now counts a swing along any
    one axis and cuts the command to the torques the joints have: no contact between the robot and a block
    goes 1.5 mm deep in those two game steps (the grasp itself touches ~0.6 mm)."""
    from hhrc_suite.tasks.distribution import TaskDistribution
    from hhrc_suite.tasks.policies import OraclePolicy

    rng = np.random.default_rng(4)
    task = [TaskDistribution.named("hhrc-v2").sample(rng, "train") for _ in range(8)][-1]
    env = gym.make("hhrc/Build-v0", task=task)
    try:
        o, info = env.reset(seed=7)
        policy, prng = OraclePolicy(), np.random.default_rng(7)
        policy.reset()
        for _ in range(2):
            o, r, term, trunc, info = env.step(policy.act(o, info["action_mask"], prng, game=env.unwrapped.game))
        e = env.unwrapped.sim_env
        assert info["physics"]["primitives"]["block"]["index"] == 0  # the block of that descent
        assert info["physics"]["primitives"]["pick"]["reason"] == "ok"
        assert e.deepest_by_kind.get("block|robot", 0.0) < 0.0015, e.deepest_by_kind
    finally:
        env.close()
