"""The robot's open fingers keep off the neighbours of the block it picks (issue 10: the deepest contact between
any two bodies at most 3 mm), measured in hhrc/Build-v0's physics (no mocks)."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments import grasp_room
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


def test_the_pick_of_a_cramped_block_keeps_the_open_fingers_off_its_neighbours():
    """Task seed 5, random, task 17: the Panda went for block0 with block9 8 cm away along the closing axis
    (a corner toward the grasp) and block19 5.6 cm away across it; of the two face grasps (finger room -14.9 and
    -33.8 mm) it took the better, and the open finger2 came down 4.86 mm into block9's corner in the final
    descent. The same four blocks here: the pick succeeds, the block reaches h1, and no contact between a
    neighbour and the robot goes deeper than 1.5 mm over the whole game step."""
    env = gym.make("hhrc/Build-v0", task=cramped_task())
    try:
        env.reset(seed=0)
        e = env.unwrapped.sim_env
        red = e.block_colors.index("red")
        others = [k for k, c in enumerate(e.block_colors) if c == "blue"]
        for k, (xy, yaw) in zip([red] + others, (TARGET,) + NEIGHBOURS):
            y = np.deg2rad(yaw)
            e.sim.data.set_joint_qpos(e.blocks[k].joints[0], np.r_[xy, 0.8226, np.cos(y / 2), 0, 0, np.sin(y / 2)])
        e.sim.forward()
        m = e.sim.model._model
        nb = {e.sim.model.geom_name2id(g) for k in others for g in e.blocks[k].contact_geoms}
        robot = {g for g in range(m.ngeom) if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith(("gripper0", "robot0"))}
        deepest = [0.0]

        def hook(sim_env):
            d = sim_env.sim.data._data
            for c in d.contact[: d.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if pair & nb and pair & robot:
                    deepest[0] = max(deepest[0], -float(c.dist))

        env.unwrapped.on_control_step = hook
        o, r, term, trunc, info = env.step(RED)
        prims = info["physics"]["primitives"]
        assert prims["block"]["index"] == red
        assert prims["pick"]["reason"] == "ok", prims
        assert info["outcome"] != "none" and info["physical_failure"] is None
        assert deepest[0] < 0.0015, deepest[0]
    finally:
        env.close()
