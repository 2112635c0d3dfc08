"""robosuite 1.5.2's ``FixedBaseRobot.control`` without its per-call lookups, bit for bit (installed with lean_control).

At each control step robosuite's ``control(action, policy_step=True)`` checks the action's length against
``action_dim`` (which builds the controllers' action limits), reads each part's actuator ranges through
``sim.model``'s wrapper with a list index (two fancy-indexed copies per part) and finds the end effector's
force-torque sensors by name, summing ``sensor_dim`` up to each (task seed 9, random, task 1, 2026-12-24: those
lookups 1.7% of the episode's samples). :func:`lean_robot_control` returns the same method with the length, the
ranges and the sensor slices found once: the same calls (``update_state``, ``set_goal``, ``run_controller``), the same
clipping (NumPy's ``clip`` ufunc, which ``np.clip`` calls) and the same pushes into the robot's proprioceptive
buffers in the same order (``tests/test_lean_control.py`` holds the state, the observations and those buffers to
robosuite's own path after every control step).
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.controllers.robot_indexes import arm_qpos_indexes
from hhrc_suite.robosuite_internals import actuator_indexes_by_part, enabled_parts

clip = np.core.umath.clip  # the ufunc np.clip calls: the same values


def sensor_slice(sim, name: str) -> slice:
    """The slice of ``sensordata`` robosuite's ``Robot.get_sensor_measurement(name)`` reads (its own sum)."""
    sid = sim.model.sensor_name2id(name)
    start = np.sum(sim.model.sensor_dim[:sid])
    return slice(int(start), int(start + sim.model.sensor_dim[sid]))


def actuator_ranges(sim, robot) -> dict:
    """Per part of ``robot``: (its actuator indexes, their lower and upper ctrl limits), as robosuite's ``control``
    clips each part's torques (the substeps' control in lean_control and the control steps' here)."""
    return {p: (idx, sim.model.actuator_ctrlrange[idx, 0].copy(), sim.model.actuator_ctrlrange[idx, 1].copy())
            for p, idx in actuator_indexes_by_part(robot).items()}


def lean_robot_control(sim, robot):
    """``robot.control`` (robosuite 1.5.2's ``FixedBaseRobot.control``) with its lookups done once; None where
    ``robot`` is of another class or its ``control`` is already replaced."""
    from robosuite.robots.fixed_base_robot import FixedBaseRobot
    from robosuite.utils import transform_utils as T

    installed = robot.__dict__.get("control")
    if type(robot) is not FixedBaseRobot or installed is not None and not getattr(installed, "lean_robot", False):
        return None
    cc, dim, ctrl, qpos = robot.composite_controller, robot.action_dim, sim.data.ctrl, sim.data.qpos
    ranges = actuator_ranges(sim, robot)
    enabled, qpos_index, data = enabled_parts(robot), arm_qpos_indexes(sim, robot), sim.data
    sensors = {arm: (sensor_slice(sim, robot.gripper[arm].important_sensors["force_ee"]),
                     sensor_slice(sim, robot.gripper[arm].important_sensors["torque_ee"])) for arm in robot.arms}
    box = np.ones(10) / 10.0

    def control(action, policy_step=False):
        assert len(action) == dim, "environment got invalid action dimension -- expected {}, got {}".format(
            dim, len(action))
        cc.update_state()
        if policy_step:
            cc.set_goal(action)
        for part_name, applied in cc.run_controller(enabled).items():
            idx, lo, hi = ranges[part_name]
            ctrl[idx] = clip(applied, lo, hi)
        if not policy_step:
            return
        robot.recent_qpos.push(qpos[qpos_index])
        robot.recent_actions.push(action)
        robot.recent_torques.push(robot.torques)
        for arm in robot.arms:
            c = robot.part_controllers[arm]
            force, torque = sensors[arm]
            sensordata = data.sensordata
            robot.recent_ee_forcetorques[arm].push(np.concatenate((np.array(sensordata[force]),
                                                                    np.array(sensordata[torque]))))
            robot.recent_ee_pose[arm].push(np.concatenate((c.ref_pos, T.mat2quat(c.ref_ori_mat))))
            robot.recent_ee_vel[arm].push(np.concatenate((c.ref_pos_vel, c.ref_ori_vel)))
            robot.recent_ee_vel_buffer[arm].push(np.concatenate((c.ref_pos_vel, c.ref_ori_vel)))
            diffs = np.vstack([robot.recent_ee_acc[arm].current,
                               robot.control_freq * np.diff(robot.recent_ee_vel_buffer[arm].buf, axis=0)])
            acc = np.array([np.convolve(col, box, mode="valid")[0] for col in diffs.transpose()])
            robot.recent_ee_acc[arm].push(acc)

    control.lean_robot = True  # (a reset installs it again, for the robot's new controllers and sim)
    return control
