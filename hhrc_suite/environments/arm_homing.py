"""Joint-space arm motion: a PD with gravity compensation, and a smooth ramp to a home configuration.

Returning home in joint space matters: the hand-over pose is at the edge of the Panda's reach
(elbow straight), and a pose servo keeps whatever arm configuration it finds, so a stretched arm
would stay stretched and later picks would time out.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hhrc_suite.controllers import robot_indexes
from hhrc_suite.robosuite_internals import actuator_indexes_by_part, enabled_parts, mj_data, mj_model

JOINT_KP = 150.0  # 1/s^2: joint-space homing stiffness (critically damped)


def joint_pd_torques(sim, robot, target) -> None:
    """Overwrite ``robot``'s arm torques with a joint PD toward ``target`` (mass-matrix scaled)
    plus gravity compensation; the gripper keeps its action."""
    qi, vi = robot_indexes.arm_qpos_indexes(sim, robot), robot_indexes.arm_qvel_indexes(sim, robot)
    act = robot_indexes.arm_actuator_ids(sim, robot)
    d = sim.data
    err = np.asarray(target, float) - d.qpos[qi]
    kp, kd = JOINT_KP, 2.0 * np.sqrt(JOINT_KP)
    # M[arm, arm] @ acc as (M @ v)[arm] with v zero off the arm (mj_mulM: the full nv x nv matrix of
    # mj_fullM, ~120 dofs with the blocks and hands, cost 1.5 ms a substep)
    v = np.zeros(sim.model.nv)
    v[vi] = kp * err - kd * d.qvel[vi]
    res = np.zeros(sim.model.nv)
    mujoco.mj_mulM(mj_model(sim), mj_data(sim), res, v)
    torque = res[vi] + d.qfrc_bias[vi]
    lo, hi = sim.model.actuator_ctrlrange[act].T
    d.ctrl[act] = np.clip(torque, lo, hi)


class HomingRamp:
    """Joint targets from ``q0`` to ``q_home``: a smoothstep in time whose peak-ish speed is
    ``speed`` rad a control step (the largest joint move sets the duration)."""

    def __init__(self, q0, q_home, speed: float):
        self.q0 = np.asarray(q0, float)
        self.dq = np.asarray(q_home, float) - self.q0
        self.steps = max(1, int(np.ceil(np.max(np.abs(self.dq)) / speed)))

    def target(self, n: int) -> np.ndarray:
        """The joint target of control step ``n`` (0-based; the home configuration from ``steps - 1`` on)."""
        s = min(1.0, (n + 1) / self.steps)
        return self.q0 + (s * s * (3.0 - 2.0 * s)) * self.dq


def lean_osc_update(controller, sim):
    """A replacement for robosuite's ``Controller.update`` of one OSC controller (one reference site,
    lite physics): the same values bit for bit with fewer calls. robosuite's ``_update_single_reference``
    looks the site's id up five times and calls ``mj_jacSite`` four times (position and rotation
    Jacobians, each twice for the velocities); here the id is looked up once and one ``mj_jacSite``
    fills both Jacobians (MuJoCo computes each output independently of the other), the velocities
    are the same ``np.dot(jac, qvel)``. None where the controller is not of that kind."""
    if (getattr(controller, "num_ref_sites", None) != 1 or not getattr(controller, "lite_physics", False)
            or not isinstance(getattr(controller, "ref_name", None), str)):
        return None
    m, d = mj_model(sim), mj_data(sim)
    sid = sim.model.site_name2id(controller.ref_name)
    nv = m.nv
    qvel_index, qpos_index = controller.qvel_index, controller.qpos_index
    c = controller

    def update(force=False):
        if not (c.new_update or force):
            return
        if force:
            sim.forward()
        c.ref_pos[:] = np.array(d.site_xpos[sid])
        c.ref_ori_mat[:, :] = np.array(d.site_xmat[sid].reshape([3, 3]))
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, sid)
        c.ref_pos_vel[:] = np.dot(jacp, d.qvel)
        c.ref_ori_vel[:] = np.dot(jacr, d.qvel)
        c.J_pos[:, :] = jacp[:, qvel_index]
        c.J_ori[:, :] = jacr[:, qvel_index]
        c.J_full[:, :] = np.vstack([c.J_pos, c.J_ori])
        c.joint_pos = np.array(d.qpos[qpos_index])
        c.joint_vel = np.array(d.qvel[qvel_index])
        mass_matrix = np.ndarray(shape=(nv, nv), dtype=np.float64, order="C")
        mujoco.mj_fullM(m, mass_matrix, d.qM)
        c.mass_matrix = mass_matrix[qvel_index, :][:, qvel_index]
        c.new_update = False

    return update


def lean_substep_control(sim, robots):
    """robosuite's ``robot.control(action, policy_step=False)`` for the substeps between control steps,
    without what it recomputes there for nothing: the action's length checked three times
    (``action_dim`` builds the controllers' action limits each time, ~3% of a control step's CPU), the
    controller origins set twice (``run_controller`` sets them again) and the actuators' ranges read
    each substep; the OSC's state update is :func:`lean_osc_update`. The same calls in the same order
    otherwise, so the same torques bit for bit. None (robosuite's own path) for robots or controllers
    of other kinds than checked here. Installed at every reset (controllers and sim may be new)."""
    from robosuite.controllers.composite.composite_controller import CompositeController
    from robosuite.controllers.parts.arm.osc import OperationalSpaceController
    from robosuite.robots.fixed_base_robot import FixedBaseRobot

    if len(robots) != 1 or type(robots[0]) is not FixedBaseRobot:
        return None
    robot = robots[0]
    cc = robot.composite_controller
    if type(cc) is not CompositeController:
        return None
    for name in robot.arms:
        c = robot.part_controllers[name]
        update = lean_osc_update(c, sim) if type(c) is OperationalSpaceController else None
        if update is not None:
            c.update = update
    ranges = {p: (idx, sim.model.actuator_ctrlrange[idx, 0].copy(), sim.model.actuator_ctrlrange[idx, 1].copy())
              for p, idx in actuator_indexes_by_part(robot).items()}
    ctrl = sim.data.ctrl

    def control():
        for part_name, applied in cc.run_controller(enabled_parts(robot)).items():
            idx, lo, hi = ranges[part_name]
            ctrl[idx] = np.clip(applied, lo, hi)

    return control
