"""The robot's open fingers keep off the neighbours of the block it picks (issue 10: the deepest contact between
any two bodies at most 3 mm), measured in hhrc/Build-v0's physics (no mocks)."""

import inspect

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.controllers import pick
from hhrc_suite.environments import grasp_room
from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.grasp_room import axis, block_square_at, finger_room, roomier_grasp
from hhrc_suite.tasks.spec import COLOR_INDEX, H1Profile, Need, Subgoal, TaskSpec

RED = COLOR_INDEX["red"]
# task seed 5, random, task 17 at its control step 3024: the block picked (block0) and its three neighbours
# within 8.1 cm (block9 with a corner toward the grasp, block19 across, block13), xy (m) and face yaw (deg)
TARGET = ((-0.1322, -0.2898), -12.6)
NEIGHBOURS = (((-0.1046, -0.2147), 30.0), ((-0.1868, -0.2781), 163.2), ((-0.0547, -0.2659), -19.9))
PANDA_OPEN = 0.0777  # m, the Panda's open pad gap (ArmHandle.spec.open_width)


def cramped_task() -> TaskSpec:
    """4 blocks: one red (the one picked), three blue neighbours."""
    return TaskSpec(
        "cramped", {"red": 1, "blue": 3},
        (Subgoal("base", (Need(("red",), 1),)), Subgoal("top", (Need(("blue",), 3),))),
        ("base", "top"), 6, H1Profile(0.0, 0.0),
    )


def _squares():
    return [block_square_at(np.array(xy), np.deg2rad(y)) for xy, y in NEIGHBOURS]


def test_both_face_grasps_of_the_cramped_block_put_an_open_finger_on_a_neighbour_and_the_refined_one_does_not():
    """The geometry alone: the two face-aligned grasps' open fingers overlap a neighbour's footprint by 15 and
    34 mm; the refined grasp (turned off the faces, moved within the open pads' room) keeps 5 mm clear."""
    c, yaw = np.array(TARGET[0]), np.deg2rad(TARGET[1])
    faces = [finger_room(c, axis(yaw + k * np.pi / 2), _squares()) for k in (0, 1)]
    assert max(faces) < -0.010
    for k in (0, 1):
        turn, offset, room = roomier_grasp(c, axis(yaw + k * np.pi / 2), _squares(), PANDA_OPEN)
        assert room == pytest.approx(finger_room(c + offset, axis(yaw + k * np.pi / 2 + turn), _squares()))
        assert abs(turn) <= grasp_room.GRASP_TURNS.max() + 1e-9
        # the moved grasp point leaves the near open pad SHIFT_MARGIN beside the (turned) cube
        width = 2 * grasp_room.BLOCK_HALF_SIZE * (abs(np.cos(turn)) + abs(np.sin(turn)))
        assert abs(offset @ axis(yaw + k * np.pi / 2 + turn)) <= 0.5 * (PANDA_OPEN - width) - grasp_room.SHIFT_MARGIN + 1e-9
    assert max(roomier_grasp(c, axis(yaw + k * np.pi / 2), _squares(), PANDA_OPEN)[2] for k in (0, 1)) >= grasp_room.ROOM_WANTED
    # a face grasp with room enough is kept as it is
    far = [block_square_at(np.array(TARGET[0]) + [0.15, 0.0], 0.0)]
    turn, offset, room = roomier_grasp(c, axis(yaw), far, PANDA_OPEN)
    assert turn == 0.0 and not offset.any() and room >= grasp_room.ROOM_WANTED


def pick_among(target, neighbours, arm_qpos=None):
    """In a 4-block task, the red block laid at ``target`` ((x, y) m, face yaw deg) and three blue ones at
    ``neighbours``, the robot at home (or its arm joints at ``arm_qpos``, at rest): ``env.step(RED)``. Returns (info, the red block's index, the deepest contact (m)
    between a neighbour and any robot geom over the whole game step, the pick's grasp yaw minus the gripper's yaw (rad))."""
    env = gym.make("hhrc/Build-v0", task=cramped_task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        red = e.block_colors.index("red")
        others = [k for k, c in enumerate(e.block_colors) if c == "blue"]
        for k, (xy, yaw) in zip([red] + others, (target,) + tuple(neighbours)):
            y = np.deg2rad(yaw)
            e.sim.data.set_joint_qpos(e.blocks[k].joints[0], np.r_[xy, 0.8226, np.cos(y / 2), 0, 0, np.sin(y / 2)])
        if arm_qpos is not None:
            r = e.robots[0]
            e.sim.data.qpos[r._ref_joint_pos_indexes] = arm_qpos
            e.sim.data.qvel[r._ref_joint_vel_indexes] = 0.0
        e.sim.forward()
        m = e.sim.model._model
        nb = {e.sim.model.geom_name2id(g) for k in others for g in e.blocks[k].contact_geoms}
        robot = {g for g in range(m.ngeom) if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(("gripper0", "robot0"))}
        deepest, swing = [0.0], [0.0]
        yaw, _, shift = env.unwrapped.block_choice.grasp_yaw(red)
        wrist = float(yaw - env.unwrapped._arm.yaw())
        point = np.asarray(target[0]) + shift[:2]
        top = e.scene.block_pos(red)[2] + grasp_room.BLOCK_HALF_SIZE
        site = e.robots[0].eef_site_id[e.robots[0].arms[0]]

        def hook(sim_env):
            d = sim_env.sim.data._data
            for c in d.contact[: d.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if pair & nb and pair & robot:
                    deepest[0] = max(deepest[0], -float(c.dist))
            if d.site_xpos[site][2] < top and sim_env.block_state[red] == ROBOT_SIDE:  # the open fingers between the neighbours
                swing[0] = max(swing[0], float(np.linalg.norm(d.site_xpos[site][:2] - point)))

        env.unwrapped.on_control_step = hook
        info = env.step(RED)[-1]
        return info, red, deepest[0], wrist, swing[0]
    finally:
        env.close()


def test_the_pick_of_a_cramped_block_keeps_the_open_fingers_off_its_neighbours():
    """Task seed 5, random, task 17: the Panda went for block0 with block9 8 cm away along the closing axis
    (a corner toward the grasp) and block19 5.6 cm away across it; of the two face grasps (finger room -14.9 and
    -33.8 mm) it took the better, and the open finger2 came down 4.86 mm into block9's corner in the final
    descent. The same four blocks here: the pick succeeds, the block reaches h1, and no contact between a
    neighbour and the robot goes deeper than 1.5 mm over the whole game step."""
    info, red, deepest, _, _ = pick_among(TARGET, NEIGHBOURS)
    prims = info["physics"]["primitives"]
    assert prims["block"]["index"] == red
    assert prims["pick"]["reason"] == "ok", prims
    assert info["outcome"] != "none" and info["physical_failure"] is None
    assert deepest < 0.0015, deepest


# task seed 2, random, task 3 at its control step 156: block1 (the one picked, 0.37 m from the pedestal's axis) between
# block9 (8.2 cm away, nearly along one face grasp's closing axis) and block7 (7.5 cm, the other way), block0 beside
NEAR_PEDESTAL_TARGET = ((-0.2231, 0.0960), 30.0)
NEAR_PEDESTAL_NEIGHBOURS = (((-0.1910, 0.0200), 20.0), ((-0.2050, 0.1687), 30.0), ((-0.1224, 0.1535), 30.0))
# the Panda's arm joints then (back from its last retreat: the gripper's yaw 1.590 rad; 1.647 at a reset)
NEAR_PEDESTAL_ARM = (-0.0073, 0.1808, -0.0102, -2.6141, -0.0356, 2.9189, 0.7824)


def test_a_refined_grasp_near_the_pedestal_keeps_the_wrist_turn_the_pedestal_rule_allows():
    """Task seed 2, random, task 3: near the pedestal build_gym takes the face grasp with the smaller wrist turn
    (29 deg, finger room -8.5 mm); the refinement turned it 25 deg more (54 deg from the gripper's yaw), the OSC swung
    the hand 13 mm sideways in the descent (joint 5 turning) and the open finger1's outer box went 4.69 mm into block9.
    Here (that block, its three neighbours and the arm's joints then): within grasp_room.WRIST_BOUND the wrist turns
    <= 45 deg, the grip site stays within pick's own pos_tol of the grasp point while it is below the blocks' tops
    (8.0 mm with the 54 deg turn), the pick succeeds, the block reaches h1, and no neighbour-robot contact goes deeper
    than 3 mm (issue 10's bound) over the whole game step."""
    info, red, deepest, wrist, swing = pick_among(NEAR_PEDESTAL_TARGET, NEAR_PEDESTAL_NEIGHBOURS, NEAR_PEDESTAL_ARM)
    prims = info["physics"]["primitives"]
    assert prims["block"]["index"] == red
    assert prims["pick"]["reason"] == "ok", prims
    assert info["outcome"] != "none" and info["physical_failure"] is None
    assert swing <= inspect.signature(pick).parameters["pos_tol"].default, swing
    assert deepest <= 0.003, deepest
    assert abs(wrist) <= np.radians(45.0) + 1e-6, np.degrees(wrist)  # grasp_room.WRIST_BOUND


def test_bounded_turns_never_turn_the_wrist_beyond_the_bound_or_the_face_grasps_own_turn():
    for wrist_deg in (0.0, 29.0, -40.0, 45.0, 61.0, -80.0):
        w = np.deg2rad(wrist_deg)
        turns = grasp_room.bounded_turns(w)
        assert 0.0 in turns
        assert np.all(np.abs(w + turns) <= max(grasp_room.WRIST_BOUND, abs(w)) + 1e-9)
        # every turn of GRASP_TURNS within the bound is kept
        kept = [t for t in grasp_room.GRASP_TURNS if abs(w + t) <= max(grasp_room.WRIST_BOUND, abs(w)) + 1e-9]
        assert np.allclose(sorted(turns), sorted(kept))
    # the near-pedestal layout's 29 deg face grasp: the unbounded refinement turns it 25 deg, the bounded one not beyond 45
    c, yaw = np.array(NEAR_PEDESTAL_TARGET[0]), np.deg2rad(NEAR_PEDESTAL_TARGET[1])
    squares = [block_square_at(np.array(xy), np.deg2rad(y)) for xy, y in NEAR_PEDESTAL_NEIGHBOURS]
    a = -axis(yaw + np.pi / 2)  # that face grasp's closing axis
    assert finger_room(c, a, squares) < 0.0
    free = roomier_grasp(c, a, squares, PANDA_OPEN)
    bounded = roomier_grasp(c, a, squares, PANDA_OPEN, wrist=np.deg2rad(29.0))
    assert np.degrees(free[0]) > 16.0
    assert abs(np.deg2rad(29.0) + bounded[0]) <= grasp_room.WRIST_BOUND + 1e-9
