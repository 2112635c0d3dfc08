"""Whether an arm can put its grip site at a pose inside its joint ranges, and the tilt that makes a
top-down grasp reachable where it is not (read from the compiled model: kinematics and ``jnt_range``).

A top-down grasp puts the wrist straight above the grip site; over a point near the robot's base the
shoulder-to-wrist distance then asks the elbow to fold past its limit (the IIWA with its long
Robotiq140, over a block 36 cm from its base). Pitching the gripper about its closing axis keeps the
pads flat on the object's faces and moves the wrist out, away from the base.
"""

from __future__ import annotations

from typing import Optional, Sequence

import mujoco
import numpy as np

from hhrc_suite.controllers.geometry import rot_error
from hhrc_suite.controllers.robot_indexes import arm_qpos_indexes, arm_qvel_indexes
from hhrc_suite.robosuite_internals import mj_model

LIMIT_MARGIN = 0.05  # rad: a pose counts as reachable only this far inside every joint range
IK_ITERS = 60  # damped least-squares iterations per pose (each a forward-kinematics pass)
IK_DAMPING = 0.05
POS_REACHED = 0.004  # m
ORI_REACHED = 0.03  # rad
TILTS = np.deg2rad([10.0, 20.0, 30.0, 40.0])  # pitches tried, smallest first, when top-down is out of range


def axis_angle_mat(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, float) / max(np.linalg.norm(axis), 1e-12)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


class ReachCheck:
    """Joint-limited inverse kinematics of one arm in a scratch ``MjData`` (the live sim is untouched)."""

    def __init__(self, arm):
        self.arm = arm
        self.m = mj_model(arm.sim)
        self.d = mujoco.MjData(self.m)
        robot = arm.robot
        self.qi = np.asarray(arm_qpos_indexes(arm.sim, robot), int)
        self.vi = np.asarray(arm_qvel_indexes(arm.sim, robot), int)
        ids = [arm.sim.model.joint_name2id(j) for j in robot.robot_joints]
        lim = np.array(self.m.jnt_range[ids], float)
        limited = self.m.jnt_limited[ids].astype(bool)
        self.lo = np.where(limited, lim[:, 0] + LIMIT_MARGIN, -np.inf)
        self.hi = np.where(limited, lim[:, 1] - LIMIT_MARGIN, np.inf)
        self.site = arm.eef_site_id

    def solve(self, pos, mat, q0: Optional[np.ndarray] = None) -> tuple[bool, np.ndarray]:
        """(reached within POS_REACHED / ORI_REACHED with every joint LIMIT_MARGIN inside its range, q)."""
        m, d = self.m, self.d
        d.qpos[:] = self.arm.sim.data.qpos
        q = np.clip(d.qpos[self.qi] if q0 is None else np.asarray(q0, float), self.lo, self.hi)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        pos, mat = np.asarray(pos, float), np.asarray(mat, float)
        for _ in range(IK_ITERS):
            d.qpos[self.qi] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            ep = pos - d.site_xpos[self.site]
            er = rot_error(mat, d.site_xmat[self.site].reshape(3, 3))
            if np.linalg.norm(ep) < POS_REACHED and np.linalg.norm(er) < ORI_REACHED:
                return True, q
            mujoco.mj_jacSite(m, d, jp, jr, self.site)
            j = np.vstack([jp[:, self.vi], jr[:, self.vi]])
            e = np.concatenate([ep, er])
            dq = j.T @ np.linalg.solve(j @ j.T + IK_DAMPING**2 * np.eye(6), e)
            q = np.clip(q + dq, self.lo, self.hi)
        return False, q

    def path(self, poses: Sequence[tuple[np.ndarray, np.ndarray]]) -> bool:
        """Whether every pose is reachable, each solved from the previous solution."""
        q = None
        for pos, mat in poses:
            ok, q = self.solve(pos, mat, q)
            if not ok:
                return False
        return True


def pitched(mat: np.ndarray, closing_dir: np.ndarray, angle: float) -> np.ndarray:
    """The grip frame ``mat`` turned by ``angle`` about the (world) closing direction."""
    return axis_angle_mat(closing_dir, angle) @ np.asarray(mat, float)


def grasp_tilt(arm, pad_points: Sequence[np.ndarray], mat: np.ndarray) -> float:
    """0 if the grip frame ``mat`` can hold at every pad point (grasp, approach, lift) inside the joint
    ranges; else the smallest pitch about the closing axis (either sense) that can, or 0 if none can."""
    check = ReachCheck(arm)

    def poses(m):
        return [(arm.site_target(p, m), m) for p in pad_points]

    if check.path(poses(mat)):
        return 0.0
    axis = arm.closing_dir(mat)
    for tilt in TILTS:
        for sign in (1.0, -1.0):
            if check.path(poses(pitched(mat, axis, sign * tilt))):
                return float(sign * tilt)
    return 0.0


def _robot_collision_geoms(arm, m) -> list[int]:
    """Ids of the geoms of this arm's robot and gripper that collide: what a swept path is measured from."""
    mine = arm.robot_bodies()
    return [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in mine and (m.geom_contype[g] or m.geom_conaffinity[g])]


def joint_path_gap(arm, q_to, geoms, samples: int = 24, distmax: float = 0.05) -> float:
    """Smallest distance (m, at most ``distmax``) between the robot's collision geoms (arm and gripper)
    and ``geoms`` (ids; held where they are now) along the straight joint-space path from the arm's
    joints now to ``q_to``, at ``samples`` points (a scratch ``MjData``: the live sim is untouched).

    A joint-space return home can sweep the gripper through what it just released: the IIWA's hand-over
    pose is higher than its home, and on the joint line between them its open Robotiq140 came down
    over the block in h1's palm and tipped it 45 deg. A negative gap (a penetration) is exact; for two
    boxes near each other MuJoCo's box-box routine gives 0.0 at any distance under ``distmax``."""
    m = mj_model(arm.sim)
    d = mujoco.MjData(m)
    d.qpos[:] = arm.sim.data.qpos
    qi = np.asarray(arm_qpos_indexes(arm.sim, arm.robot), int)
    q0, q1 = np.array(d.qpos[qi]), np.asarray(q_to, float)
    robot = _robot_collision_geoms(arm, m)
    gap = float(distmax)
    for s in np.linspace(0.0, 1.0, samples):
        d.qpos[qi] = q0 + s * (q1 - q0)
        mujoco.mj_kinematics(m, d)
        for a in robot:
            for b in geoms:
                gap = min(gap, float(mujoco.mj_geomDistance(m, d, int(a), int(b), distmax, None)))
    return gap


def cartesian_path_gap(arm, poses: Sequence[tuple[np.ndarray, np.ndarray]], geoms, step: float = 0.02,
                       distmax: float = 0.05) -> float:
    """Smallest distance (m, at most ``distmax``) between the robot's collision geoms (arm and gripper) and
    ``geoms`` (ids; held where they are now) as the grip site goes in straight lines from its pose now
    through ``poses`` ((position, frame) pairs), sampled every ``step`` m: each sample solved by
    :class:`ReachCheck` from the previous one (the frame turned toward the next pose's over the first
    half of each leg; the servo turns the wrist faster than it moves), in its scratch ``MjData``.

    What a primitive's straight Cartesian leg would sweep: the Panda's pick approach from home, diagonally
    down toward a block 12 cm from h1's fingertips, brought its hand down on h1's ring and little fingers
    (85-88 N, task seed 5 task 11). Geom pairs whose bounding spheres are more than ``distmax`` apart are
    not measured."""
    check = ReachCheck(arm)
    m, d = check.m, check.d
    robot = np.array(_robot_collision_geoms(arm, m), int)
    others = np.array([int(g) for g in geoms], int)
    if not len(robot) or not len(others):
        return float(distmax)
    others_pos = np.array(arm.sim.data.geom_xpos[others])
    reach = m.geom_rbound[robot][:, None] + m.geom_rbound[others][None, :] + distmax
    p0, r0, q = np.array(arm.eef_pos), np.array(arm.eef_mat), None
    gap = float(distmax)
    for pos, mat in poses:
        pos, mat = np.asarray(pos, float), np.asarray(mat, float)
        v = rot_error(mat, r0)
        n = max(1, int(np.ceil(np.linalg.norm(pos - p0) / step)))
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            turn = min(1.0, 2.0 * s)
            frame = axis_angle_mat(v, float(np.linalg.norm(v)) * turn) @ r0 if np.linalg.norm(v) > 1e-9 else mat
            _, q = check.solve(p0 + s * (pos - p0), frame, q)
            d.qpos[check.qi] = q
            mujoco.mj_kinematics(m, d)
            near = np.linalg.norm(d.geom_xpos[robot][:, None, :] - others_pos[None, :, :], axis=2) < reach
            for a, b in zip(*np.nonzero(near)):
                gap = min(gap, float(mujoco.mj_geomDistance(m, d, int(robot[a]), int(others[b]), distmax, None)))
        p0, r0 = pos, mat
    return gap
