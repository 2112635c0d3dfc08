"""What a primitive needs to know of a gripper, read from the compiled model (no per-robot constants).

:func:`gripper_spec` opens and closes the gripper once on nothing, in a scratch copy of the
simulation (the arm held at its initial pose), through the gripper's own ``format_action`` ramp and
the actuator control ranges, and measures where the finger pads are relative to the control site,
how wide they open, how narrow they close and how many control steps closing takes.
:func:`object_width` measures an object's extent along the closing axis from its geoms' boxes (a mesh's
vertices).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from hhrc_suite.controllers.robot_indexes import arm_qpos_indexes, arm_qvel_indexes, gripper_actuator_ids
from hhrc_suite.robosuite_internals import mj_data, mj_model

OPEN_STEPS = 25  # control steps of "open" before measuring (every gripper here opens in fewer)
MAX_CLOSE_STEPS = 150  # closing is measured for at most this long (the Jaco's force-limited fingers: ~60)
SETTLED = 1e-3  # m: closing counts as done once the pad gap is this close to where it stops


@dataclass(frozen=True)
class GripperSpec:
    """Gripper geometry and timing in the grip-site frame (m, control steps)."""

    pad_offset: np.ndarray  # center between the finger pads, relative to the grip site (site frame)
    closing_axis: np.ndarray  # unit vector from the right pad(s) to the left pad(s) (site frame)
    approach_axis: int  # the site-frame axis that points down at the initial pose (palm to fingertips)
    tip_depth: float  # how far the fingers reach beyond the pad center along the approach axis
    open_width: float  # gap between the pad surfaces, fully open
    closed_width: float  # gap between the pad surfaces after closing on nothing
    close_steps: int  # control steps from fully open until the fingers stop, closing on nothing
    # gap with "open" kept on until the pads stop (the actuators at their range's open end); wider than
    # open_width only for a gripper whose command ramps slowly (the Jaco's 0.01 a step: 58 mm after
    # OPEN_STEPS, 95 mm after 100), and how many control steps of "open" from the reset command that takes
    wide_width: float = 0.0
    wide_steps: int = 0
    # the gripper's collision geoms, fully open (after OPEN_STEPS): (geom id, position, rotation) in the site frame
    open_geoms: tuple = ()
    # the gripper's ramped command (``current_action``) after OPEN_STEPS of "open", where close_steps counts from
    open_command: tuple = ()


def _geom_ids(m, names) -> list[int]:
    return [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in names]


def geom_corners(m, d, gid: int) -> np.ndarray:
    """World coordinates of the 8 corners of a geom's bounding box."""
    c, h = m.geom_aabb[gid, :3], m.geom_aabb[gid, 3:]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = c + signs * h
    return d.geom_xpos[gid] + local @ d.geom_xmat[gid].reshape(3, 3).T


def geom_points(m, d, gid: int) -> np.ndarray:
    """World points that bound a geom: a mesh's vertices (its exact extent in any direction; the corners
    of its box overstate a round one's: PickPlaceCan's 50 mm can measured 57 mm across at a 30 deg yaw),
    else the 8 corners of its bounding box."""
    if m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_MESH and m.geom_dataid[gid] >= 0:
        k = int(m.geom_dataid[gid])
        v = m.mesh_vert[m.mesh_vertadr[k]: m.mesh_vertadr[k] + m.mesh_vertnum[k]]
        return d.geom_xpos[gid] + v @ d.geom_xmat[gid].reshape(3, 3).T
    return geom_corners(m, d, gid)


def _pads(m, d, left, right, site) -> tuple[np.ndarray, np.ndarray, float]:
    """(pad center in the site frame, closing axis in the site frame, gap between pad surfaces)."""
    pl = np.mean([d.geom_xpos[g] for g in left], axis=0)
    pr = np.mean([d.geom_xpos[g] for g in right], axis=0)
    axis = pl - pr
    axis /= max(np.linalg.norm(axis), 1e-9)
    # inner surfaces: the right pads' farthest point toward the left and the left's toward the right
    r_in = max(float(np.dot(c, axis)) for g in right for c in geom_corners(m, d, g))
    l_in = min(float(np.dot(c, axis)) for g in left for c in geom_corners(m, d, g))
    rs = d.site_xmat[site].reshape(3, 3)
    center = 0.5 * (pl + pr)
    return rs.T @ (center - d.site_xpos[site]), rs.T @ axis, max(0.0, l_in - r_in)


def _scratch(env, robot) -> mujoco.MjData:
    m = mj_model(env.sim)
    d = mujoco.MjData(m)
    d.qpos[:] = env.sim.data.qpos
    d.qpos[arm_qpos_indexes(env.sim, robot)] = robot.init_qpos
    d.ctrl[:] = env.sim.data.ctrl
    mujoco.mj_forward(m, d)
    return d


def _run_gripper(env, robot, g, act, d, command: float, steps: int, measure):
    """Step the scratch data with the gripper ramping toward ``command``; the arm is held still."""
    m = mj_model(env.sim)
    q0 = np.array(robot.init_qpos)
    qi, vi = arm_qpos_indexes(env.sim, robot), arm_qvel_indexes(env.sim, robot)
    lo, hi = m.actuator_ctrlrange[act, 0], m.actuator_ctrlrange[act, 1]
    substeps = max(1, int(round(env.control_timestep / m.opt.timestep)))
    out = []
    for _ in range(steps):
        a = np.asarray(g.format_action(np.full(g.dof, command)), float)
        d.ctrl[act] = 0.5 * (hi + lo) + 0.5 * (hi - lo) * a
        for _ in range(substeps):
            mujoco.mj_step(m, d)
            d.qpos[qi], d.qvel[vi] = q0, 0.0
        mujoco.mj_forward(m, d)
        out.append(measure())
    return out


def measure_gripper(env, robot_index: int = 0, arm: str | None = None) -> GripperSpec:
    """Measure a gripper (see the module doc); the live simulation is not touched."""
    robot = env.robots[robot_index]
    arm = arm or robot.arms[0]
    g = robot.gripper[arm]
    m = mj_model(env.sim)
    left = _geom_ids(m, g.important_geoms["left_fingerpad"])
    right = _geom_ids(m, g.important_geoms["right_fingerpad"])
    site = robot.eef_site_id[arm]
    act = gripper_actuator_ids(env.sim, g)
    saved = np.array(getattr(g, "current_action", np.zeros(g.dof)), float).copy()
    d = _scratch(env, robot)
    try:
        g.current_action = np.zeros(g.dof)
        _run_gripper(env, robot, g, act, d, -1.0, OPEN_STEPS, lambda: None)
        opened = tuple(float(x) for x in np.ravel(g.current_action))
        center, axis, open_gap = _pads(m, d, left, right, site)
        tip = _tip_depth(m, d, g, site, center)
        shape = _geom_poses(m, d, g, site)
        gaps = _run_gripper(env, robot, g, act, d, 1.0, MAX_CLOSE_STEPS, lambda: _pads(m, d, left, right, site)[2])
        down = _approach(d, site)[0]
        d = _scratch(env, robot)
        g.current_action = np.zeros(g.dof)
        wide = np.asarray(_run_gripper(env, robot, g, act, d, -1.0, MAX_CLOSE_STEPS,
                                       lambda: _pads(m, d, left, right, site)[2]))
    finally:
        g.current_action = saved
    gaps = np.asarray(gaps)
    close_steps = int(np.flatnonzero(np.abs(gaps - gaps[-1]) < SETTLED)[0] + 1)
    wide_steps = int(np.flatnonzero(wide >= wide.max() - SETTLED)[0] + 1)
    return GripperSpec(center, axis, down, tip, float(open_gap), float(gaps[-1]), close_steps,
                       float(max(wide.max(), open_gap)), wide_steps, shape, opened)


def _ramp_steps(g, start) -> int:
    """Control steps of "close" the gripper's own ``format_action`` ramp takes from the command ``start``
    until the command stops changing (its closed end); the gripper's command is restored."""
    saved = np.array(g.current_action, float).copy()
    try:
        g.current_action = np.array(start, float).copy()
        prev = np.array(g.current_action, float)
        for k in range(4 * MAX_CLOSE_STEPS):
            g.format_action(np.ones(g.dof))
            now = np.array(g.current_action, float)
            if np.allclose(now, prev):
                return k
            prev = now
        return 4 * MAX_CLOSE_STEPS
    finally:
        g.current_action = saved


def extra_close_steps(env, robot_index: int = 0, arm: str | None = None) -> int:
    """How many more control steps closing takes from the gripper's command now than from the opening
    ``close_steps`` was measured from (OPEN_STEPS of "open" from the reset command): the steps of its own
    command ramp between the two (0 for a gripper without a ramp, or one opened no further). With "open"
    sent through a long approach (a half turn of the wrist) the Jaco's 0.01-a-step ramp opens on to its
    range's end, 75 steps of ramp beyond the measured opening."""
    robot = env.robots[robot_index]
    g = robot.gripper[arm or robot.arms[0]]
    spec = gripper_spec(env, robot_index, arm)
    if not hasattr(g, "current_action") or not spec.open_command:
        return 0
    now = np.ravel(np.array(g.current_action, float))
    if now.shape != (len(spec.open_command),):
        return 0
    return max(0, _ramp_steps(g, now) - _ramp_steps(g, spec.open_command))


def _geom_poses(m, d, g, site) -> tuple:
    """(geom id, position, rotation) of the gripper's collision geoms in the site frame, now."""
    rs, p = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
    out = []
    for name in g.contact_geoms:
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid >= 0:
            out.append((gid, rs.T @ (d.geom_xpos[gid] - p), rs.T @ d.geom_xmat[gid].reshape(3, 3)))
    return tuple(out)


def open_gripper_gap(env, spec: GripperSpec, site_pos, site_mat, geoms, distmax: float = 0.02) -> float:
    """Smallest distance (m, at most ``distmax``) between the gripper's collision geoms, fully open with
    the grip site at (``site_pos``, ``site_mat``), and ``geoms`` (ids) where they are now (a scratch
    ``MjData``: the live sim is untouched)."""
    m = mj_model(env.sim)
    d = mujoco.MjData(m)
    d.qpos[:] = env.sim.data.qpos
    mujoco.mj_kinematics(m, d)
    site_pos, site_mat = np.asarray(site_pos, float), np.asarray(site_mat, float)
    for gid, pos, rot in spec.open_geoms:
        d.geom_xpos[gid] = site_pos + site_mat @ pos
        d.geom_xmat[gid] = (site_mat @ rot).reshape(-1)
    gap = float(distmax)
    for gid, _, _ in spec.open_geoms:
        for b in geoms:
            gap = min(gap, float(mujoco.mj_geomDistance(m, d, int(gid), int(b), distmax, None)))
    return gap


def _approach(d, site) -> tuple[int, np.ndarray]:
    """The site-frame axis (index, signed unit vector) pointing most nearly down (at the initial pose)."""
    down = d.site_xmat[site].reshape(3, 3).T @ np.array([0.0, 0.0, -1.0])
    k = int(np.argmax(np.abs(down)))
    v = np.zeros(3)
    v[k] = np.sign(down[k])
    return k, v


def _tip_depth(m, d, g, site, center) -> float:
    """How far the gripper's collision geoms reach beyond the pad center, along the approach direction."""
    rs, p = d.site_xmat[site].reshape(3, 3), d.site_xpos[site]
    a = _approach(d, site)[1]
    deepest = float(np.dot(a, center))
    for name in g.contact_geoms:
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        if gid >= 0:
            deepest = max(deepest, max(float(np.dot(a, rs.T @ (c - p))) for c in geom_corners(m, d, gid)))
    return deepest - float(np.dot(a, center))


def gripper_spec(env, robot_index: int = 0, arm: str | None = None) -> GripperSpec:
    """:func:`measure_gripper`, cached on the env (per robot and arm, per compiled model)."""
    robot = env.robots[robot_index]
    arm = arm or robot.arms[0]
    cache = env.__dict__.setdefault("_hhrc_gripper_specs", {})
    key = (robot_index, arm, env.sim.model.nbody, mj_model(env.sim).neq, mj_model(env.sim).nexclude)
    if key not in cache:
        cache[key] = measure_gripper(env, robot_index, arm)
    return cache[key]


def pad_gap(env, robot_index: int = 0, arm: str | None = None) -> float:
    """The gap between the finger pads' surfaces now (m), in the live simulation."""
    robot = env.robots[robot_index]
    arm = arm or robot.arms[0]
    g, m = robot.gripper[arm], mj_model(env.sim)
    left = _geom_ids(m, g.important_geoms["left_fingerpad"])
    right = _geom_ids(m, g.important_geoms["right_fingerpad"])
    return _pads(m, mj_data(env.sim), left, right, robot.eef_site_id[arm])[2]


def held_gaps(env, robot_index: int = 0, arm: str | None = None) -> tuple[float, ...]:
    """Pad gap (m) the fingers settle at after k control steps of "close" from fully open and then a held
    command (0), for k = 0 .. the measured closing time; () for a gripper without a command ramp (0 would
    not hold its command there). Measured in a scratch ``MjData`` like :func:`measure_gripper`, cached."""
    robot = env.robots[robot_index]
    arm = arm or robot.arms[0]
    g = robot.gripper[arm]
    cache = env.__dict__.setdefault("_hhrc_held_gaps", {})
    key = (robot_index, arm, env.sim.model.nbody, mj_model(env.sim).neq, mj_model(env.sim).nexclude)
    if key in cache:
        return cache[key]
    if not hasattr(g, "current_action"):
        cache[key] = ()
        return ()
    m = mj_model(env.sim)
    left = _geom_ids(m, g.important_geoms["left_fingerpad"])
    right = _geom_ids(m, g.important_geoms["right_fingerpad"])
    site, act = robot.eef_site_id[arm], gripper_actuator_ids(env.sim, g)
    saved = np.array(g.current_action, float).copy()
    out = []
    try:
        for k in range(gripper_spec(env, robot_index, arm).close_steps + 1):
            d = _scratch(env, robot)
            g.current_action = np.zeros(g.dof)
            _run_gripper(env, robot, g, act, d, -1.0, OPEN_STEPS, lambda: None)
            _run_gripper(env, robot, g, act, d, 1.0, k, lambda: None)
            _run_gripper(env, robot, g, act, d, 0.0, OPEN_STEPS, lambda: None)
            out.append(_pads(m, d, left, right, site)[2])
    finally:
        g.current_action = saved
    cache[key] = tuple(float(x) for x in out)
    return cache[key]


def collision_geoms(env, geoms) -> list[int]:
    """Ids of the named geoms that collide."""
    m = mj_model(env.sim)
    return [i for i in _geom_ids(m, geoms) if i >= 0 and m.geom_contype[i] | m.geom_conaffinity[i]]


def geoms_under(env, ids, point) -> list[int]:
    """The geoms (ids) whose box covers ``point`` in xy, seen from above (x, y of the box in the geom frame
    is only "from above" for an upright geom: good enough for a part lying on a table)."""
    m, d = mj_model(env.sim), mj_data(env.sim)
    out = []
    for i in ids:
        local = d.geom_xmat[i].reshape(3, 3).T @ (np.asarray(point, float) - d.geom_xpos[i]) - m.geom_aabb[i, :3]
        if np.all(np.abs(local[:2]) <= m.geom_aabb[i, 3:5] + 0.002):
            out.append(i)
    return out


def object_width(env, geoms, point, direction) -> float:
    """Extent (m) along ``direction`` (world) of the object geoms whose box covers ``point`` in xy
    (all of them if none does: a cube's one geom, a nut's handle)."""
    m, d = mj_model(env.sim), mj_data(env.sim)
    ids = collision_geoms(env, geoms)
    direction = np.asarray(direction, float) / max(np.linalg.norm(direction), 1e-9)
    under = [geom_points(m, d, i) for i in geoms_under(env, ids, point)]
    corners = np.concatenate(under or [geom_points(m, d, i) for i in ids])
    proj = corners @ direction
    return float(proj.max() - proj.min())


def object_extent(env, geoms, direction) -> float:
    """Extent (m) along ``direction`` (world) of all of an object's collision geoms (a nut's handle
    and its ring; for a one-geom object the same as :func:`object_width`)."""
    m, d = mj_model(env.sim), mj_data(env.sim)
    ids = collision_geoms(env, geoms)
    if not ids:
        return 0.0
    direction = np.asarray(direction, float) / max(np.linalg.norm(direction), 1e-9)
    proj = np.concatenate([geom_points(m, d, i) for i in ids]) @ direction
    return float(proj.max() - proj.min())
