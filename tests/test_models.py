"""MJCF models: palette, blocks, hands (and their driver), arena; a scene without a robot."""

import ast
from pathlib import Path

import numpy as np
import pytest
from robosuite.utils.binding_utils import MjSim

from hhrc_suite.models import COLOR_NAMES, PALETTE
from hhrc_suite.models.arenas import HHRCArena, build_slot_positions
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE, BlockObject
from hhrc_suite.models.hands import HumanHandObject, flush_on_palm, min_jerk, quat_mul, yaw_quat


def test_palette_is_pure_python_and_complete():
    assert set(PALETTE) == {"red", "green", "blue", "yellow", "orange", "purple", "cyan", "white"}
    assert COLOR_NAMES == tuple(PALETTE)
    for rgba in PALETTE.values():
        assert len(rgba) == 4 and all(0.0 <= c <= 1.0 for c in rgba)
    src = Path(__file__).resolve().parents[1] / "hhrc_suite" / "models" / "palette.py"
    imported = set()
    for node in ast.walk(ast.parse(src.read_text())):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
    assert not imported & {"robosuite", "mujoco", "numpy"}


def test_palette_agrees_with_the_games_color_names():
    """tasks.spec.COLOR_NAMES is the one list of the game's colors (index = action id); the models
    hold only the RGBA of each name, in the same order."""
    from hhrc_suite.tasks.spec import COLOR_NAMES as GAME_COLORS

    assert tuple(PALETTE) == GAME_COLORS == COLOR_NAMES


def test_block_colors_and_size():
    b = BlockObject("b0", color="cyan")
    vis = [g for g in b.get_obj().iter("geom") if g.get("group") == "1"]
    assert vis and all(np.allclose([float(v) for v in g.get("rgba").split()], PALETTE["cyan"]) for g in vis)
    assert 0.04 <= 2 * BLOCK_HALF_SIZE <= 0.05
    assert b.contact_geoms == ["b0_box"]
    with pytest.raises(ValueError, match="unknown block color"):
        BlockObject("b1", color="magenta")


@pytest.mark.parametrize("fingers", [False, True], ids=["mitten", "fingers"])
def test_hand_has_palm_fingers_thumb_and_mirrors(fingers):
    """The rigid mitten (``HHRC_FINGERS=0``) and the hand with fingers that move (the default): the parts, and the
    left hand the right one's mirror image (the mitten's thumb on -y on the right; the moving hand's index finger
    there, its thumb on the palm's center line, on a child body)."""
    right = HumanHandObject("hr", side="right", fingers=fingers)
    left = HumanHandObject("hl", side="left", fingers=fingers)
    names = set(right.contact_geoms)
    parts = ["palm", "index1", "middle1", "ring1", "little1", "thumb1", "forearm"] if fingers else [
        "palm", "index0", "middle2", "ring1", "little2", "thumb2"]
    for part in parts:
        assert f"hr_{part}" in names
    side_part = "index1" if fingers else "thumb2"
    geom_r = [g for g in right.get_obj().iter("geom") if g.get("name") == f"hr_{side_part}"][0]
    geom_l = [g for g in left.get_obj().iter("geom") if g.get("name") == f"hl_{side_part}"][0]
    yr = float(geom_r.get("fromto").split()[1])
    yl = float(geom_l.get("fromto").split()[1])
    assert yr < 0 < yl and yr == pytest.approx(-yl)
    if fingers:  # the thumb's body: mirrored too (on the center line), its hinge at the heel of the palm
        body_r = [b for b in right.get_obj().iter("body") if b.get("name") == "hr_thumb"][0]
        body_l = [b for b in left.get_obj().iter("body") if b.get("name") == "hl_thumb"][0]
        pr, pl = (np.array(b.get("pos").split(), float) for b in (body_r, body_l))
        assert pr[1] == pytest.approx(-pl[1]) and pr[0] == pytest.approx(pl[0]) and pr[0] < 0
    with pytest.raises(ValueError):
        HumanHandObject("bad", side="middle")


def test_arena_slots_and_cameras():
    arena = HHRCArena(n_build_slots=6)
    assert arena.build_slot_positions.shape == (6, 3)
    assert len({tuple(np.round(p, 4)) for p in arena.build_slot_positions}) == 6
    names = {c.get("name") for c in arena.worldbody.iter("camera")}
    assert {"hhrc_overview", "hhrc_handover"} <= names
    slots = [g for g in arena.worldbody.iter("geom") if (g.get("name") or "").startswith("build_slot")]
    assert len(slots) == 6 and all(g.get("contype") == "0" for g in slots)
    assert build_slot_positions(0).shape == (0, 3)
    with pytest.raises(ValueError):
        build_slot_positions(-1)


def test_min_jerk_profile():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)
    assert min_jerk(2.0) == 1.0 and min_jerk(-1.0) == 0.0
    s = [min_jerk(t) for t in np.linspace(0, 1, 21)]
    assert all(b >= a for a, b in zip(s, s[1:]))


def _mat(q):
    import mujoco

    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.asarray(q, float))
    return m.reshape(3, 3)


@pytest.mark.parametrize("palm_side", [1.0, -1.0])
def test_flush_on_palm_lays_a_tilted_block_flat_keeping_its_yaw_and_its_reach_to_the_palm(palm_side):
    """A block taken 6 deg tilted is held with a face flat on the palm (face normal along hand z), at the
    yaw it had, and with its side toward the palm where its lowest (or highest) point was."""
    import mujoco

    half = np.array([0.0225, 0.0225, 0.0225])
    tilt = np.empty(4)
    mujoco.mju_axisAngle2Quat(tilt, np.array([0.6, 0.8, 0.0]), np.radians(6.0))
    yaw = yaw_quat(0.5)
    flipped = quat_mul(np.array([0.0, 1.0, 0.0, 0.0]), yaw) if palm_side < 0 else yaw  # block upside down
    q = quat_mul(tilt, flipped)
    pos = np.array([0.004, -0.003, palm_side * 0.035])
    new_pos, new_q = flush_on_palm(pos, q, half)
    rel, flat = _mat(q), _mat(new_q)
    assert np.isclose(abs(flat[2]).max(), 1.0, atol=1e-9)  # one block axis exactly along the palm normal
    assert np.allclose(flat, _mat(flipped), atol=1e-9)  # the least turn undoes the horizontal-axis tilt: the yaw stays
    near_before = pos[2] - palm_side * (np.abs(rel[2]) @ half)  # the block's point nearest the palm plane
    near_after = new_pos[2] - palm_side * (np.abs(flat[2]) @ half)
    assert np.isclose(near_before, near_after, atol=1e-9)
    assert np.allclose(new_pos[:2], pos[:2]) and abs(new_pos[2]) < abs(pos[2])  # moved toward the palm only
    same_pos, same_q = flush_on_palm(new_pos, new_q, half)  # already flat: unchanged
    assert np.allclose(same_pos, new_pos) and np.allclose(np.abs(same_q), np.abs(new_q))


def test_scene_hand_carries_block_by_weld():
    """No robot: the scene builder with 3 blocks; h1 grasps a block in its palm and carries it."""
    from hhrc_suite.models.blocks import block_is_upright
    from hhrc_suite.models.scene import HHRCScene

    scene = HHRCScene(["red", "green", "blue"], n_build_slots=3)
    model = scene.build(robots=[])
    sim = MjSim.from_xml_string(model.get_xml())
    scene.setup_references(sim)
    scene.reset_hands()
    h1 = scene.drivers["h1"]
    sim.forward()
    # put block0 on h1's palm, let it settle, grasp
    top = h1.palm_pos + np.array([0, 0, BLOCK_HALF_SIZE + 0.002])
    sim.data.set_joint_qpos(scene.blocks[0].joints[0], np.concatenate([top, h1.target_quat]))
    for i, b in enumerate(scene.blocks[1:], start=1):
        sim.data.set_joint_qpos(b.joints[0], np.array([-0.15, 0.1 * i, 0.83, 1, 0, 0, 0]))
    sim.forward()
    for _ in range(100):
        sim.step()
    assert block_is_upright(scene.block_xmat(0))
    rel0 = h1.hand_xmat.T @ (scene.block_pos(0) - h1.hand_pos)
    h1.grasp("block0")
    assert h1.is_holding("block0") and not h1.is_holding("block1")
    # away from h2's waiting hand (toward it, h1's fingers met h2's thumb and, with the stiff contacts of
    # the hands, friction held h1 5 mm off its target)
    goal = h1.target_pos + np.array([0.12, -0.06, 0.05])
    h1.move_to(goal, yaw_quat(0.4), steps=20)
    n = 0
    while not h1.done:
        h1.step()
        n += 1
        for _ in range(25):
            sim.step()
    for _ in range(100):
        sim.step()
    assert n == 20
    assert np.linalg.norm(h1.hand_pos - goal) < 0.005
    rel1 = h1.hand_xmat.T @ (scene.block_pos(0) - h1.hand_pos)
    assert np.linalg.norm(rel1 - rel0) < 0.002  # held at the relative pose it had when grasped
    h1.release()
    for _ in range(200):
        sim.step()
    assert not h1.is_holding()
    assert np.linalg.norm(scene.block_pos(0) - h1.palm_pos) < 0.05  # released into the palm, rests there
    with pytest.raises(KeyError):
        h1.grasp("nope")
    with pytest.raises(ValueError, match="unknown block color"):
        HHRCScene(["red", "mauve"])
