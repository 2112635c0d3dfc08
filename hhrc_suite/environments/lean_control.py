"""Per-substep work of ``HHRCBuild`` without robosuite's (and our own) repeated Python overhead, bit for bit.

The physics is stepped ~12 times a control step, and between two MuJoCo substeps robosuite runs the robot's
controllers, sets the torques and advances every observable's clock in Python. What is here computes the very
same values with the same floating point operations, only with fewer calls, lookups and copies (profile of the
oracle episode of task seed 6, task 6, 2026-12-24: 51360 substeps, MuJoCo's step 6.5 s of 15.6 s; the rest Python):

- :func:`lean_substep_control`: arm_homing's ``lean_substep_control`` (robosuite's ``robot.control`` between control
  steps, without its repeated checks) with the controllers' methods below installed on the controllers themselves
  (so robosuite's own control steps use them too) and the actuator ranges applied by NumPy's ``clip`` ufunc itself
  (``np.clip`` is a Python wrapper around it: the same values, ~4 us less a call).
- :func:`lean_osc_update`: the OSC's state update with the arm's 7 x 7 block of the mass matrix gathered straight
  from MuJoCo's sparse ``qM`` by indices found once (``mj_fullM`` only copies those entries into the dense nv x nv
  matrix, 73 x 73 and more with the blocks and hands, of which the update then copied the block; the block keeps
  the Fortran order of that copy: numba compiles the OSC's math per memory layout, and rounds differently in C order).
- :func:`lean_osc_run`: the OSC's ``run_controller`` with the base site's velocities from one ``mj_jacSite``.
- :func:`lean_grip_run`: the simple gripper controller's ``run_controller`` and ``update``.
- :func:`lean_update_state`: the composite controller's origins with the sites looked up once.
- :class:`JointPD`: arm_homing's homing PD (``joint_pd_torques``) with its lookups kept, the ``clip`` ufunc and slices.
- :func:`update_observables`: robosuite's ``Observable.update`` for each observable, called only at the substeps
  where it samples or its period ends; at the others only its clock advances (the one thing ``update`` does there;
  :func:`hhrc_suite.robosuite_internals.advance_observable_clock`, robosuite's private fields being read only there).

``tests/test_lean_control.py`` holds the state after every control step to robosuite's own path bit for bit.
"""

from __future__ import annotations

import mujoco
import numpy as np
from robosuite.utils.observables import Observable

from hhrc_suite.controllers.robot_indexes import arm_actuator_ids, arm_qpos_indexes, arm_qvel_indexes
from hhrc_suite.environments.arm_homing import JOINT_KP
from hhrc_suite.environments.arm_homing import lean_substep_control as robosuite_substeps
from hhrc_suite.environments.lean_robot import actuator_ranges, lean_robot_control
from hhrc_suite.robosuite_internals import advance_observable_clock, enabled_parts, mj_data, mj_model

clip = np.core.umath.clip  # the ufunc np.clip calls: the same values


def mass_matrix_index(m, dofs) -> np.ndarray | None:
    """Indices into ``qM`` (MuJoCo's sparse inertia) of the dense mass matrix's ``dofs`` x ``dofs`` block, found by
    passing ``mj_fullM`` the numbers 1..nM (it copies entries, it computes nothing); None where an entry of the block
    is structurally zero (not stored: the gather would not give mj_fullM's zero)."""
    probe = np.arange(1, m.nM + 1, dtype=np.float64)
    dense = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, dense, probe)
    block = dense[np.ix_(dofs, dofs)]
    if np.any(block <= 0):
        return None
    return np.ascontiguousarray((block.astype(np.int64) - 1).T)  # (transposed: see lean_osc_update)


def lean_osc_update(controller, sim):
    """arm_homing's ``lean_osc_update`` (robosuite's OSC state update, one reference site, lite physics) with the
    mass matrix gathered from ``qM`` (:func:`mass_matrix_index`) and no temporary dense matrix; None where the
    controller is not of that kind or the block cannot be gathered."""
    if (getattr(controller, "num_ref_sites", None) != 1 or not getattr(controller, "lite_physics", False)
            or not isinstance(getattr(controller, "ref_name", None), str)):
        return None
    m, d = mj_model(sim), mj_data(sim)
    c = controller
    qvel_index, qpos_index = np.asarray(c.qvel_index), np.asarray(c.qpos_index)
    m_index = mass_matrix_index(m, qvel_index)
    if m_index is None:
        return None
    sid = sim.model.site_name2id(c.ref_name)
    nv = m.nv
    site_xpos, site_xmat, qvel, qpos, qM = d.site_xpos, d.site_xmat, d.qvel, d.qpos, d.qM

    def update(force=False):
        if not (c.new_update or force):
            return
        if force:
            sim.forward()
        c.ref_pos[:] = site_xpos[sid]
        c.ref_ori_mat[:, :] = site_xmat[sid].reshape(3, 3)
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, sid)
        c.ref_pos_vel[:] = np.dot(jacp, qvel)
        c.ref_ori_vel[:] = np.dot(jacr, qvel)
        c.J_pos[:, :] = jacp[:, qvel_index]
        c.J_ori[:, :] = jacr[:, qvel_index]
        c.J_full[:3] = c.J_pos
        c.J_full[3:] = c.J_ori
        c.joint_pos = qpos[qpos_index]
        c.joint_vel = qvel[qvel_index]
        c.mass_matrix = qM[m_index].T  # Fortran order, as the old update's fancy-indexed block (numba's OSC math
        # is compiled per memory layout, and its C-order version rounds differently)
        c.new_update = False

    return update


def lean_osc_run(controller, sim):
    """robosuite 1.5's ``OperationalSpaceController.run_controller`` (no interpolators, a "base" or "world" input
    frame) with the robot base site's velocities from one ``mj_jacSite`` (robosuite's ``get_site_xvelp`` and
    ``get_site_xvelr`` each look the site up by name and fill a Jacobian of which they keep one half) and without
    copies of arrays that are only read: the same operations on the same values, the same numba functions with
    arguments of the same memory layouts. None where the controller is not of that kind."""
    from robosuite.controllers.parts.arm import osc

    c = controller
    if (type(c) is not osc.OperationalSpaceController or "run_controller" in c.__dict__ or c.interpolator_pos is not None
            or c.interpolator_ori is not None or c.input_ref_frame not in ("base", "world")):
        return None
    m, d = mj_model(sim), mj_data(sim)
    base_sid = sim.model.site_name2id(f"{c.naming_prefix}{c.part_name}_center")
    nv, qvel, bias, qvel_index, in_base = m.nv, d.qvel, d.qfrc_bias, c.qvel_index, c.input_ref_frame == "base"

    def run_controller():
        c.update()
        if in_base:
            desired_world_pos = c.origin_pos + np.dot(c.origin_ori, c.goal_pos)
            desired_world_ori = np.dot(c.origin_ori, c.goal_ori)
        else:
            desired_world_pos, desired_world_ori = c.goal_pos, c.goal_ori
        ori_error = osc.orientation_error(desired_world_ori, c.ref_ori_mat)
        position_error = desired_world_pos - c.ref_pos
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacSite(m, d, jacp, jacr, base_sid)
        vel_pos_error = -(c.ref_pos_vel - np.dot(jacp, qvel))
        desired_force = np.multiply(position_error, c.kp[0:3]) + np.multiply(vel_pos_error, c.kd[0:3])
        vel_ori_error = -(c.ref_ori_vel - np.dot(jacr, qvel))
        desired_torque = np.multiply(ori_error, c.kp[3:6]) + np.multiply(vel_ori_error, c.kd[3:6])
        lambda_full, lambda_pos, lambda_ori, nullspace_matrix = osc.opspace_matrices(c.mass_matrix, c.J_full, c.J_pos, c.J_ori)
        if c.uncoupling:
            decoupled_wrench = np.concatenate([np.dot(lambda_pos, desired_force), np.dot(lambda_ori, desired_torque)])
        else:
            decoupled_wrench = np.dot(lambda_full, np.concatenate([desired_force, desired_torque]))
        c.torques = np.dot(c.J_full.T, decoupled_wrench) + bias[qvel_index]
        c.torques += osc.nullspace_torques(c.mass_matrix, nullspace_matrix, c.initial_joint, c.joint_pos, c.joint_vel)
        c.new_update = True  # (robosuite's Controller.run_controller)
        return c.torques

    return run_controller


def lean_grip_run(controller, sim):
    """robosuite 1.5's ``SimpleGripController.run_controller`` and its ``update`` (no interpolator): the gripper's
    joint state copied, the goal scaled to the actuators' range (whose midpoint and half width are computed as
    robosuite does, once for the range arrays the controller holds). None where it is not of that kind."""
    from robosuite.controllers.parts.gripper.simple_grip import SimpleGripController

    c = controller
    if (type(c) is not SimpleGripController or "run_controller" in c.__dict__ or "update" in c.__dict__
            or c.interpolator is not None):
        return None
    d = mj_data(sim)
    qpos, qvel = d.qpos, d.qvel
    scaling = {}

    def run_controller():
        if c.goal_qvel is None:
            c.set_goal(np.zeros(c.control_dim))
        if c.new_update:  # GripperController.update
            c.joint_pos = qpos[c.qpos_index]
            c.joint_vel = qvel[c.qvel_index]
            c.new_update = False
        c.vels = desired_qvel = np.array(c.goal_qvel)
        if c.use_action_scaling:
            key = (id(c.actuator_min), id(c.actuator_max))
            if key not in scaling:
                ctrl_range = np.stack([c.actuator_min, c.actuator_max], axis=-1)
                scaling.clear()
                scaling[key] = (0.5 * (ctrl_range[:, 1] + ctrl_range[:, 0]), 0.5 * (ctrl_range[:, 1] - ctrl_range[:, 0]))
            bias, weight = scaling[key]
            c.vels = bias + weight * desired_qvel
        c.new_update = True
        return c.vels

    return run_controller


def lean_update_state(cc, sim):
    """robosuite 1.5's ``CompositeController.update_state`` (each arm's controller origin: its part's center site)
    with the sites' ids looked up once; None where ``cc`` overrides it."""
    if "update_state" in cc.__dict__ or type(cc).update_state is not _composite_update_state():
        return None
    d = mj_data(sim)
    sites = [(cc.part_controllers[arm], sim.model.site_name2id(
        f"{cc.part_controllers[arm].naming_prefix}{cc.part_controllers[arm].part_name}_center")) for arm in cc.arms]

    def update_state():
        for c, sid in sites:
            c.update_origin(np.array(d.site_xpos[sid]), np.array(d.site_xmat[sid].reshape([3, 3])))

    return update_state


def _composite_update_state():
    from robosuite.controllers.composite.composite_controller import CompositeController

    return CompositeController.update_state


def lean_substep_control(sim, robots):
    """arm_homing's ``lean_substep_control`` with :func:`lean_osc_update` and the ``clip`` ufunc; None (robosuite's
    own path) where that one is None. The OSC's update is replaced for the control steps too (robosuite calls the
    controller's ``update``)."""
    if robosuite_substeps(sim, robots) is None:
        return None
    robot = robots[0]
    cc = robot.composite_controller
    for name in robot.arms:
        c = robot.part_controllers[name]
        update, run = lean_osc_update(c, sim), lean_osc_run(c, sim)
        if update is not None:
            c.update = update
        if run is not None:
            c.run_controller = run
    for c in cc.part_controllers.values():
        run = lean_grip_run(c, sim)
        if run is not None:
            c.run_controller = run
    update_state = lean_update_state(cc, sim)
    if update_state is not None:
        cc.update_state = update_state
    robot_control = lean_robot_control(sim, robot)  # the control steps' robot.control (lean_robot.py)
    if robot_control is not None:
        robot.control = robot_control
    ranges, ctrl, enabled = actuator_ranges(sim, robot), sim.data.ctrl, enabled_parts(robot)

    def control():
        for part_name, applied in cc.run_controller(enabled).items():
            idx, lo, hi = ranges[part_name]
            ctrl[idx] = clip(applied, lo, hi)

    return control


class JointPD:
    """arm_homing's ``joint_pd_torques`` (the homing joint PD with gravity compensation) for one robot of one sim,
    its indices (as slices where consecutive), ranges and buffers kept: the same operations, so the same torques."""

    def __init__(self, sim, robot):
        self.m, self.d = mj_model(sim), mj_data(sim)
        self.qi = np.asarray(arm_qpos_indexes(sim, robot))
        self.vi = np.asarray(arm_qvel_indexes(sim, robot))
        self.act = np.asarray(arm_actuator_ids(sim, robot))
        self.lo, self.hi = (r.copy() for r in sim.model.actuator_ctrlrange[self.act].T)
        self.kp, self.kd = JOINT_KP, 2.0 * np.sqrt(JOINT_KP)
        self.v, self.res = np.zeros(self.m.nv), np.zeros(self.m.nv)  # v stays zero off the arm
        self.qi, self.vi, self.act = (as_slice(i) for i in (self.qi, self.vi, self.act))
        self.qpos, self.qvel, self.ctrl, self.bias = self.d.qpos, self.d.qvel, self.d.ctrl, self.d.qfrc_bias

    def __call__(self, target) -> None:
        vi = self.vi
        err = np.asarray(target, float) - self.qpos[self.qi]
        self.v[vi] = self.kp * err - self.kd * self.qvel[vi]
        mujoco.mj_mulM(self.m, self.d, self.res, self.v)
        self.ctrl[self.act] = clip(self.res[vi] + self.bias[vi], self.lo, self.hi)


def as_slice(index):
    """``index`` (ascending consecutive integers) as a slice: the same elements, read without a fancy-index copy."""
    index = np.asarray(index)
    if index.ndim == 1 and len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


def update_observables(observables, dt: float, obs_cache: dict, force: bool = False) -> None:
    """``observable.update(timestep=dt, obs_cache=obs_cache, force=force)`` for each of ``observables``; for
    robosuite's own ``Observable`` class (not a subclass), a substep where it neither samples nor ends its period only adds ``dt``
    to its clock, as ``update`` does there (the same sum, the same comparisons as robosuite 1.5's)."""
    for o in observables:
        if force or o.__class__ is not Observable or "update" in o.__dict__:
            o.update(timestep=dt, obs_cache=obs_cache, force=force)
            continue
        if advance_observable_clock(o, dt):  # (robosuite_internals: the clock alone has no public route)
            o.update(timestep=dt, obs_cache=obs_cache, force=False)
