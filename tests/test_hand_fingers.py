"""Fingers that move (HHRC_FINGERS=1, hhrc_suite/models/hand_fingers.py): the hands' fingers and thumb close on a
block and stay on it, a palm-down hold has them on the block's opposite faces, the weld log counts palm-down
holds without them, and the robot's action space is untouched."""

import numpy as np
import pytest
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.block_state import IN_H2
from hhrc_suite.models import hand_fingers
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.hands import PALM_TOP_Z, palm_down_quat, yaw_quat
from hhrc_suite.models.arenas import H2_YAW
from hhrc_suite.tasks.spec import H1Profile, Need, Subgoal, TaskSpec


def two_blocks() -> TaskSpec:
    return TaskSpec("tiny", {"red": 1, "blue": 1},
                    (Subgoal("base", (Need(("red",), 1),)), Subgoal("top", (Need(("blue",), 1),))),
                    ("top", "base"), 6, H1Profile(0.0, 0.0))


def make_env(monkeypatch, fingers: bool):
    monkeypatch.setattr(hand_fingers, "FINGERS", fingers)
    env = robosuite.make("HHRCBuild", robots="Panda", task=two_blocks(), seed=0)
    env.reset()
    return env


def block_on_palm(env, hand: str, i: int) -> None:
    """Block ``i`` resting square on ``hand``'s palm center (palm up), still; nobody's script moves it."""
    drv = env.scene.drivers[hand]
    q = np.array(env.sim.data.body_xquat[drv.hand_body_id])
    pos = drv.hand_pos + drv.hand_xmat @ np.array([0.0, 0.0, PALM_TOP_Z + BLOCK_HALF_SIZE + 0.0005])
    joint = env.blocks[i].joints[0]
    env.sim.data.set_joint_qpos(joint, np.concatenate([pos, q]))
    env.sim.data.set_joint_qvel(joint, np.zeros(6))
    env.block_state[i] = IN_H2  # not on the robot's side: no hand-over is detected, no act starts
    env.sim.forward()


def hold(env, steps: int, each=None) -> list:
    a = np.zeros(env.action_dim)
    out = []
    for _ in range(steps):
        env.step(a)
        if each is not None:
            out.append(each())
    return out


@pytest.fixture
def fingers_env(monkeypatch):
    env = make_env(monkeypatch, True)
    yield env
    env.close()


def test_robot_action_space_and_actuators_untouched(fingers_env, monkeypatch):
    env = fingers_env
    m = env.sim.model._model
    names = [m.actuator(k).name for k in range(m.nu)]
    assert names[-4:] == ["h1_fingers_flex_servo", "h1_thumb_flex_servo", "h2_fingers_flex_servo", "h2_thumb_flex_servo"]
    robot_idx = sorted(int(k) for idx in env.robots[0]._ref_actuators_indexes_dict.values() for k in np.atleast_1d(idx))
    assert max(robot_idx) < m.nu - 4  # the robot's actuators come first, where robosuite's indices point
    mitten = make_env(monkeypatch, False)
    try:
        assert env.action_dim == mitten.action_dim
        assert [np.asarray(x).tolist() for x in env.action_spec] == [np.asarray(x).tolist() for x in mitten.action_spec]
        assert mitten.sim.model._model.nu == m.nu - 4
    finally:
        mitten.close()


def test_fingers_close_on_a_block_and_stay_in_contact(fingers_env):
    env, name = fingers_env, fingers_env.blocks[0].name
    h2 = env.scene.drivers["h2"]
    block_on_palm(env, "h2", 0)
    hold(env, 5)
    assert not h2.fingers_touch_any(name)  # open, the fingers and thumb are off the block
    h2.close()  # (close_on(name) is this, for callers that name the block)
    touching = hold(env, 15, each=lambda: h2.fingers_touching(name))
    assert all(touching[6:]), touching  # both sides press it within a few steps, and go on pressing
    assert np.all(h2.finger_forces(name) > hand_fingers.PINCH_FORCE)
    h2.open()
    hold(env, 8)
    assert not h2.fingers_touch_any(name)


def test_palm_down_hold_has_thumb_and_fingers_on_opposite_faces(fingers_env):
    env, name = fingers_env, fingers_env.blocks[0].name
    h2 = env.scene.drivers["h2"]
    block_on_palm(env, "h2", 0)
    h2.close_on(name)
    hold(env, 8)
    env.hand_takes("h2", 0, "test")  # the hold weld on, fingers around the block
    before = dict(env.weld_log)
    h2.move_to(h2.target_pos + np.array([0.0, 0.0, 0.05]), palm_down_quat(H2_YAW), steps=12)
    around = hold(env, 20, each=h2.fingers_around)
    assert h2.hand_xmat[2, 2] < -0.99 and all(around[12:])
    # the contacts: the finger side on the block's +x face (hand frame), the thumb side on its -x face
    m, d = env.sim.model._model, env.sim.data._data
    block = h2.block_body[name]
    sides = {0: [], 1: []}
    for k in range(d.ncon):
        b1, b2 = int(m.geom_bodyid[d.contact.geom1[k]]), int(m.geom_bodyid[d.contact.geom2[k]])
        other = b2 if b1 == block else b1 if b2 == block else None
        if other in h2.grip.side_of_body:
            sides[h2.grip.side_of_body[other]].append(h2.hand_xmat.T @ (d.contact.pos[k] - env.scene.block_pos(0)))
    fingers, thumb = np.array(sides[0]), np.array(sides[1])
    assert len(fingers) and len(thumb)
    assert np.all(fingers[:, 0] > BLOCK_HALF_SIZE - 0.004) and np.all(thumb[:, 0] < -BLOCK_HALF_SIZE + 0.004)
    # palm down, held with fingers around it: logged palm down, none without them
    assert env.weld_log["palm_down"] - before["palm_down"] >= 8
    assert env.weld_log["palm_down_unpinched"] == before["palm_down_unpinched"]
    # the block hangs from the hand by its fingers' friction alone too: the weld off, it stays in the hand
    env.sim.data._data.eq_active[h2.hold_eq[name]] = 0
    z0 = env.scene.block_pos(0)[2]
    hold(env, 10)
    assert h2.fingers_touching(name) and abs(env.scene.block_pos(0)[2] - z0) < 0.003


def test_weld_log_counts_palm_down_holds_without_fingers(monkeypatch):
    env = make_env(monkeypatch, False)
    try:
        h2 = env.scene.drivers["h2"]
        assert not h2.has_fingers and not h2.fingers_touching(env.blocks[0].name)
        block_on_palm(env, "h2", 0)
        hold(env, 3)
        env.hand_takes("h2", 0, "test")
        h2.move_to(h2.target_pos + np.array([0.0, 0.0, 0.05]), palm_down_quat(H2_YAW), steps=10)
        hold(env, 16)
        log = env.weld_log
        assert log["palm_down"] > 0 and log["palm_down_unpinched"] == log["palm_down"]
        h2.move_to(h2.target_pos, yaw_quat(H2_YAW), steps=4)
    finally:
        env.close()


def test_open_fingers_stay_off_their_hinge_limits(fingers_env):
    """Open (target 0), the finger and thumb hinges sit inside their range (its lower end -0.05 rad): no joint-limit
    row comes and goes in the constraint arrays step to step. (With the range starting at 0, the limit rows toggled
    with the hinges' 1e-4 rad jitter and shifted the contact rows: a contact force read in a script stage, after
    ``mj_step1`` and before the solve, was another row's, e.g. 0.01 N for h2's palm pressing 8 N in a refusal's push.)"""
    env = fingers_env
    m, d = env.sim.model._model, env.sim.data._data
    import mujoco

    flex = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{h}_{j}") for h in ("h1", "h2") for j in hand_fingers.FLEX_JOINTS}
    limits = []
    for _ in range(10):
        hold(env, 1)
        limits.append(sum(1 for k in range(d.nefc) if d.efc_type[k] == mujoco.mjtConstraint.mjCNSTR_LIMIT_JOINT
                          and int(d.efc_id[k]) in flex))
    assert limits == [0] * 10, limits


def test_a_grip_that_touches_then_holds_lightly(fingers_env):
    """Once both sides touch the block (``HandDriver.hold_light``, h2's grip stages' end at the pass point), the hinges'
    force limits drop to ``HOLD_TORQUE``: the fingers and thumb stay on the block but press it only lightly (at the full squeeze the
    shorter thumb pressed 14 N to the fingers' 8 and twisted a welded block 3-5 deg in the hand)."""
    env, name = fingers_env, fingers_env.blocks[0].name
    h2 = env.scene.drivers["h2"]
    block_on_palm(env, "h2", 0)
    h2.close_on(name)
    hold(env, 8)
    assert h2.fingers_touching(name)
    h2.hold_light()
    m = env.sim.model._model
    assert np.allclose([m.actuator_forcerange[a][1] for a in h2.grip.act], hand_fingers.HOLD_TORQUE)
    forces = hold(env, 10, each=lambda: h2.finger_forces(name))
    assert all(np.all(f >= hand_fingers.PINCH_FORCE) and np.all(f < 4.0) for f in forces[3:]), forces
    h2.close_on(name)  # a new grip squeezes at the full force limit again
    assert np.allclose([m.actuator_forcerange[a][1] for a in h2.grip.act], hand_fingers.GRIP_TORQUE)
