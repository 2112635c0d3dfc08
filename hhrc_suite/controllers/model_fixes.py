"""Contact fixes for robosuite 1.5.2's robot and gripper models, as one call on any environment.

:func:`apply_model_fixes` excludes contacts between two bodies of the same robot (arm, mount and
its grippers) that already touch in the robot's initial configuration. A robot model never
starts in self-collision on purpose, so such a contact is a modelling defect; in 1.5.2 two of them
break manipulation (see docs/upstream_model_fixes.md):

- Sawyer: ``link0_collision`` (on ``right_l0``) overlaps ``base_col`` (on ``right_arm_base_link``).
  MuJoCo's parent filter does not apply because the base is welded to the world, so the contact
  force cancels the joint-0 torque and reaches stop 2-10 cm short.
- Robotiq85 (Kinova3, UR5e): each inner finger overlaps its inner knuckle (parts of one four-bar
  linkage), so it stops closing at a 61 mm gap in free air. The model couples the linkage only by a
  weak tendon spring, so with the contact gone the linkage is closed by joint equalities (LINKAGES).
  The Robotiq140 (IIWA) has the same overlaps but no such fix here: its contacts hold its linkage
  together (excluded, the fingers fold), and it closes fully with them, so they are kept.

The pairs are found from the compiled model (no per-robot list), written as ``<exclude>`` elements
into ``env.model`` and re-applied on every hard reset.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco

from hhrc_suite.controllers.robot_indexes import arm_qpos_indexes, gripper_qpos_indexes
from hhrc_suite.robosuite_internals import mj_model, wrap_load_model

PENETRATION = 1e-4  # m: contacts closer than this at the initial pose are defects (margins are 0 here)

# Four-bar linkages that the model leaves open (joint -> (driving joint, ratio)): robosuite's
# Robotiq85 couples them only by a weak tendon spring, so without the knuckle contact the inner finger
# swings free. The ratios are the mimic joints of Robotiq's own URDF (robotiq_arg2f_85_model).
LINKAGES = {
    "Robotiq85Gripper": {
        "left_inner_knuckle_joint": ("finger_joint", 1.0),
        "left_inner_finger_joint": ("finger_joint", -1.0),
        "right_inner_knuckle_joint": ("right_outer_knuckle_joint", 1.0),
        "right_inner_finger_joint": ("right_outer_knuckle_joint", -1.0),
    },
}


def _prefixes(robot) -> list[str]:
    """Naming prefixes of a robot's arm model, its mount and its grippers."""
    model = robot.robot_model
    out = [model.naming_prefix]
    mount = getattr(model, "mount", None)
    if mount is not None:
        out.append(mount.naming_prefix)
    grippers = robot.gripper.values() if isinstance(robot.gripper, dict) else [robot.gripper]
    out += [g.naming_prefix for g in grippers if g is not None]
    return [p for p in out if p]


def _initial_data(env) -> mujoco.MjData:
    """A scratch copy of the sim's state with every robot at its initial joint positions."""
    m = mj_model(env.sim)
    d = mujoco.MjData(m)
    d.qpos[:] = env.sim.data.qpos
    for robot in env.robots:
        d.qpos[arm_qpos_indexes(env.sim, robot)] = robot.init_qpos
        grippers = robot.gripper if isinstance(robot.gripper, dict) else {}
        for arm, g in grippers.items():
            idx = gripper_qpos_indexes(env.sim, g) if robot.has_gripper[arm] else None
            if idx is not None and len(idx) == len(g.init_qpos):
                d.qpos[idx] = g.init_qpos
    mujoco.mj_forward(m, d)
    return d


def _loose_linkages(robot) -> list[str]:
    """Prefixes of grippers whose linkage only their self-contacts hold together (no LINKAGES entry):
    excluding those contacts would let the fingers fold (robosuite's Robotiq140)."""
    grippers = robot.gripper.values() if isinstance(robot.gripper, dict) else [robot.gripper]
    return [g.naming_prefix for g in grippers if g is not None and type(g).__name__ not in LINKAGES]


def self_contacts(env, fixable_only: bool = True) -> list[tuple[str, str]]:
    """Body-name pairs of one robot (arm, mount, grippers) in contact at the robot's initial pose
    (``fixable_only``: without pairs inside a gripper whose linkage those contacts hold, see
    :func:`_loose_linkages`)."""
    m = mj_model(env.sim)
    d = _initial_data(env)
    groups = [(_prefixes(r), _loose_linkages(r) if fixable_only else []) for r in env.robots]
    pairs = set()
    for c in d.contact[: d.ncon]:
        if c.dist > PENETRATION:  # touching counts: a soft contact at dist 0 already pushes
            continue
        b1 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[c.geom1])) or ""
        b2 = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[c.geom2])) or ""
        for prefixes, keep in groups:
            if any(b1.startswith(p) for p in prefixes) and any(b2.startswith(p) for p in prefixes):
                if any(b1.startswith(p) and b2.startswith(p) for p in keep):
                    continue
                pairs.add(tuple(sorted((b1, b2))))
    return sorted(pairs)


def linkage_constraints(env) -> list[tuple[str, str, float]]:
    """(joint, driving joint, ratio) equalities that close the grippers' open linkages (see LINKAGES)."""
    out = []
    for robot in env.robots:
        grippers = robot.gripper.values() if isinstance(robot.gripper, dict) else [robot.gripper]
        for g in grippers:
            for joint, (driver, ratio) in LINKAGES.get(type(g).__name__, {}).items():
                out.append((g.naming_prefix + joint, g.naming_prefix + driver, ratio))
    return out


def _add_fixes(model, pairs, links) -> None:
    have_eq = {(e.get("joint1"), e.get("joint2")) for e in model.equality.findall("joint")}
    for j1, j2, ratio in links:
        if (j1, j2) not in have_eq:
            ET.SubElement(model.equality, "joint", attrib={
                "joint1": j1, "joint2": j2, "polycoef": f"0 {ratio:g} 0 0 0", "solref": "0.005 1"})
    have = {(e.get("body1"), e.get("body2")) for e in model.contact.findall("exclude")}
    for b1, b2 in pairs:
        if (b1, b2) not in have:
            ET.SubElement(model.contact, "exclude", attrib={"body1": b1, "body2": b2})


def apply_model_fixes(env) -> list[tuple[str, str]]:
    """Exclude the self-contacts of every robot in a robosuite env (see the module doc).

    Call once after ``robosuite.make``; it rebuilds the simulation (one hard reset: call
    ``env.reset()`` afterwards as usual) and keeps the fix on later hard resets. Idempotent.
    Returns the excluded body pairs (empty for robots without such a defect, e.g. the Panda).
    """
    done = getattr(env, "_model_fix_pairs", None)
    if done is not None:
        return list(done)
    pairs = self_contacts(env)
    links = linkage_constraints(env)
    env._model_fix_pairs = pairs
    if not pairs and not links:
        return []
    wrap_load_model(env, lambda: _add_fixes(env.model, pairs, links))
    hard = env.hard_reset
    env.hard_reset = True
    try:
        env.reset()
    finally:
        env.hard_reset = hard
    remaining = self_contacts(env)
    if remaining:
        raise RuntimeError(f"apply_model_fixes: self-contacts left after the fix: {remaining}")
    return list(pairs)

