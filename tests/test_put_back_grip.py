"""h1's put-back (human_fumble.put_back_stages) takes a block only touching it with fingers and thumb around it, and
no take anywhere switches a weld on across a gap (``HHRCBuild.hand_takes``), measured in HHRCBuild's physics.

The two scenes are the blocks near the fumbled block where ``where_it_lies`` decided on a put-back in
``bench_physics_real.py`` (main 80ff6f1, benchmarks/results/physics_real_v24_final_seed{9,4}.json): task seed 9, random,
task 1 (block15 leaning 41 deg on an edge; h1's reach stopped on a neighbour 8.9 mm over it, its grip timed out and
the weld took it across the gap: 5 welded steps without contact) and task seed 4, random, task 18 (block7 tilted
between neighbours; only the thumb touched it, the weld took it: 5 palm-down steps without fingers around)."""

import mujoco
import numpy as np
import pytest
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments import human_fumble
from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.human_fumble import where_it_lies
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.models.arenas import H1_YAW, H2_REST_POS, H2_YAW, HANDOVER_POS
from hhrc_suite.models.hands import yaw_quat
from hhrc_suite.tasks.spec import H1Profile, Need, Subgoal, TaskSpec

# (the fumbled block's index, the qpos (x, y, z, quaternion wxyz) of it and of every block within 16 cm of it)
SCENES = {
    "seed9_random_task1": (7, [
        [-0.242416, 0.115359, 0.822483, 0.906308, 0.0, 0.0, 0.422618], [-0.23764, 0.200345, 0.822483, 0.906297, 0.0, 0.0, 0.422641],
        [-0.081252, 0.134372, 0.822483, 0.905591, -0.0, -0.0, 0.424151], [-0.243083, 0.017804, 0.822483, 0.766044, 0.0, 0.0, 0.642788],
        [-0.08815, 0.208666, 0.822483, 0.906308, 0.0, 0.0, 0.422618], [-0.056917, -0.010596, 0.822483, 1.0, 0.0, 0.0, 0.0],
        [-0.163128, 0.208666, 0.822483, 0.906308, 0.0, 0.0, 0.422618],
        [-0.143694, 0.119416, 0.8317, 0.934881, 0.347747, -0.024823, -0.066735]]),
    "seed4_random_task18": (4, [
        [-0.105998, 0.059119, 0.822477, 0.865619, -4.3e-05, 2.8e-05, 0.500703], [-0.218936, 0.192829, 0.822483, 0.948117, 0.0, 0.0, 0.317922],
        [-0.059969, 0.181594, 0.822483, 0.984937, 0.0, 0.0, 0.172911], [-0.17797, 0.079502, 0.822483, 0.965926, 0.0, 0.0, 0.258819],
        [-0.108198, 0.118546, 0.827922, 0.616276, -0.689546, 0.157788, -0.346168],
        [-0.084207, 0.265729, 0.822483, 0.572068, 0.415618, -0.572068, 0.415618], [-0.172718, 0.004362, 0.822483, 1.0, 0.0, 0.0, 0.0],
        [-0.06, 0.000918, 0.822483, 0.984808, 0.0, 0.0, 0.173648], [-0.24, 0.121358, 0.822483, 0.984808, 0.0, 0.0, 0.173648],
        [-0.24, 0.037463, 0.822483, 0.965926, 0.0, 0.0, 0.258819], [-0.146127, 0.2025, 0.822483, 0.866025, 0.0, 0.0, 0.5]]),
}


def scene_env(qpos):
    n = len(qpos)
    blocks = {"red": 1, "blue": min(8, n - 1), **({"green": n - 9} if n > 9 else {})}
    spec = TaskSpec("near", blocks, (Subgoal("base", (Need(("red",), 1),)), Subgoal("top", (Need(("blue", "green"), 2),))),
                    ("base", "top"), 30, H1Profile(0.0, 0.0))
    env = robosuite.make("HHRCBuild", robots="Panda", task=spec, seed=0)
    env.reset()
    for j, q in enumerate(qpos):
        env.sim.data.set_joint_qpos(env.blocks[j].joints[0], np.array(q))
        env.sim.data.set_joint_qvel(env.blocks[j].joints[0], np.zeros(6))
    env.sim.forward()
    return env


def run_put_back(env, i: int, max_steps: int = 700):
    """The end of a fumble of block ``i`` whose check (``where_it_lies``) finds it needs a put-back, run to its end.
    Returns (the fumble's info, the stage names in order, per control step h1 held block ``i``: its hand's gap)."""
    info, box = {"put_back": False}, {}
    home = np.array(HANDOVER_POS, float)
    # h2's waiting hand up, out of the way of h1's forearm, as the fumble's reach leaves it (``H2_MAKE_WAY``; at rest,
    # h1's forearm turned to 227 deg met it and the simulation blew up)
    up2 = np.array(H2_REST_POS, float) + human_fumble.H2_MAKE_WAY
    stages = [Stage("makes_way", {"h2": lambda: (up2, yaw_quat(H2_YAW), 4)}),
              Stage("lands", then=where_it_lies(env, i, box, info)),
              Stage("turn_back", {"h1": lambda: (home, yaw_quat(H1_YAW), 8)}),
              Stage("return", {"h1": lambda: (home, yaw_quat(H1_YAW), 4)})]
    script = box["script"] = HumanScript("drop", stages, block=i, tail_from="return")
    script.fumble = info
    env.script = script
    names, held_gaps, a = [], [], np.zeros(env.action_dim)
    for _ in range(max_steps):
        env.step(a)
        if script.stage_name is not None and (not names or names[-1] != script.stage_name):
            names.append(script.stage_name)
        if env.h1.holding == env.blocks[i].name:
            held_gaps.append(env.hand_touch("h1", i)[0])
        if script.done:
            break
    assert script.done
    return info, names, held_gaps


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_a_put_back_whose_grip_fails_takes_nothing_across_a_gap_and_leaves_the_block(scene):
    """In both scenes the reach ends without fingers and thumb around the block (on the seed-9 scene 8.9 mm over it,
    stopped by a neighbour). Before: the weld took it anyway (seed 9: one transfer at an 8.9 mm gap, 5 welded steps
    without contact; seed 4: 5 palm-down steps without fingers around). Now no take happens; the reach has pressed
    the block upright, in the robot's reach, so h1 leaves it there (no failure: the robot picks it from there)."""
    i, qpos = SCENES[scene]
    env = scene_env(qpos)
    try:
        info, names, held_gaps = run_put_back(env, i)
        assert info["put_back"] and "pb_takes" in names
        assert all(t["gap_m"] <= 0.0 for t in env.transfers), env.transfers
        assert env.weld_log["no_contact"] == 0 and env.weld_log["palm_down_unpinched"] == 0, env.weld_log
        assert all(g < 0.0 for g in held_gaps)
        # the fallback's outcome: h1 left the block (nothing held), upright in reach, on the robot's side
        assert info.get("left") and env.h1.holding is None and env.block_state[i] == ROBOT_SIDE
        assert names[-1] == "pb_leave_home" and "carry" not in names
        assert env.physical_failures == []
        assert env.in_reach(env.scene.block_pos(i))
    finally:
        env.close()


def test_a_put_back_tries_another_yaw_then_leaves_a_block_it_cannot_grip_and_reports_it(monkeypatch):
    """No grip ever holds (``put_back_gripped`` false) and the block counts as out of the robot's reach: h1 reaches
    twice (``PUT_BACK_TRIES``), the second time at another face-aligned yaw, then leaves the block and reports
    ``put_back_no_grip``; the block stays on the robot's side (out of reach, Build-v0 then truncates the episode
    and charges the rest of the horizon, ``tasks.truncation``)."""
    monkeypatch.setattr(human_fumble, "put_back_gripped", lambda env, i: False)
    monkeypatch.setattr(human_fumble, "in_reach", lambda p: False)
    i, qpos = SCENES["seed9_random_task1"]
    env = scene_env(qpos)
    try:
        info, names, held_gaps = run_put_back(env, i)
        assert names.count("pb_takes") == human_fumble.PUT_BACK_TRIES == 2 and info["retries"] == 1
        first, second = info["tried"]
        assert abs((second - first + np.pi) % (2 * np.pi) - np.pi) > np.pi / 4  # another face-aligned yaw
        assert env.transfers == [] and held_gaps == [] and env.h1.holding is None
        assert info.get("left") and env.block_state[i] == ROBOT_SIDE
        assert env.physical_failures == [f"put_back_no_grip:{env.blocks[i].name}"]
    finally:
        env.close()


def test_a_take_without_contact_is_refused_and_reported():
    """``hand_takes`` with h2 at rest, far from the block: no weld, no transfer, a failure named for it."""
    i, qpos = SCENES["seed4_random_task18"]
    env = scene_env(qpos)
    try:
        assert env.hand_touch("h2", 0)[0] > 0.05
        assert env.hand_takes("h2", 0, "test") is False
        assert env.h2.holding is None and env.transfers == []
        assert env.physical_failures == [f"take_without_contact:h2:{env.blocks[0].name}"]
    finally:
        env.close()


def test_a_put_back_reaching_again_keeps_h1s_forearm_clear_of_the_gripper(monkeypatch):
    """Task seed 10, random, task 6: the fumbled block lay at (-0.218, -0.234) with faces at 61/151/241 deg; h1's
    first reach (151 deg) failed, it reached again at 241 deg, 82 deg from its own yaw, its forearm 1 cm under the
    gripper at home, and rising to leave it met finger1 (3 safety events, 0.82 N). Here that block on the seed-9
    scene, no grip ever holds and the block counts as out of reach: the second yaw keeps the forearm ``GRIP_CLEAR``
    from the gripper (before: 241 deg, the forearm 7.1 mm from it here), and no part of h1 touches the robot."""
    monkeypatch.setattr(human_fumble, "put_back_gripped", lambda env, i: False)
    monkeypatch.setattr(human_fumble, "in_reach", lambda p: False)
    i, qpos = SCENES["seed9_random_task1"]
    qpos = [list(q) for q in qpos]
    half = np.deg2rad(61.0) / 2
    qpos[i] = [-0.218, -0.234, 0.822483, np.cos(half), 0.0, 0.0, np.sin(half)]
    env = scene_env(qpos)
    m, d = env.sim.model._model, env.sim.data._data
    fore = m.geom("h1_forearm").id
    grip = [g for g in range(m.ngeom) if m.geom(g).name.startswith("gripper0_") and m.geom_contype[g]]
    gaps = []
    env.on_control_step = lambda e: gaps.append(min(mujoco.mj_geomDistance(m, d, fore, g, 0.2, None) for g in grip))
    try:
        info, names, _ = run_put_back(env, i)
        assert names.count("pb_takes") == 2 and info.get("left")
        assert min(gaps) > 0.03, min(gaps)  # (before, at 241 deg: 7.1 mm; now 160 mm)
        assert env.safety_events == [], env.safety_events
        assert env.physical_failures == [f"put_back_no_grip:{env.blocks[i].name}"]
    finally:
        env.close()
