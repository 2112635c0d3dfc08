"""A robosuite robot's joint and actuator indices in the MuJoCo model, from robosuite 1.5.2's public names.

robosuite keeps these as private attributes of the robot (``_ref_joint_pos_indexes``, ``_ref_joint_vel_indexes``,
``_ref_gripper_joint_pos_indexes[arm]``, ``_ref_joint_gripper_actuator_indexes[arm]``,
``_ref_arm_joint_actuator_indexes``);
here they are computed the way robosuite computes them, from the public ``robot.robot_joints``,
``robot.robot_model.arm_actuators`` and the gripper model's ``joints`` and ``actuators`` looked up in ``sim.model``
(``tests/test_public_robot_indexes.py`` checks they equal robosuite's own).
What has no public route in robosuite 1.5.2 (the raw MuJoCo model and data, the per-part actuator dict, the enabled
parts) is read in :mod:`hhrc_suite.robosuite_internals`, the one module that touches robosuite's private names.
"""

from __future__ import annotations


def arm_qpos_indexes(sim, robot) -> list:
    """qpos addresses of the robot's arm joints (robosuite's ``robot._ref_joint_pos_indexes``)."""
    return [sim.model.get_joint_qpos_addr(j) for j in robot.robot_joints]


def arm_qvel_indexes(sim, robot) -> list:
    """qvel addresses of the robot's arm joints (robosuite's ``robot._ref_joint_vel_indexes``)."""
    return [sim.model.get_joint_qvel_addr(j) for j in robot.robot_joints]


def arm_actuator_ids(sim, robot) -> list:
    """Actuator ids of the robot's arm joints (robosuite's ``robot._ref_arm_joint_actuator_indexes``)."""
    return [sim.model.actuator_name2id(a) for a in robot.robot_model.arm_actuators]


def gripper_qpos_indexes(sim, gripper) -> list:
    """qpos addresses of ``gripper``'s joints (``robot.gripper[arm]``: robosuite's
    ``robot._ref_gripper_joint_pos_indexes[arm]``)."""
    return [sim.model.get_joint_qpos_addr(j) for j in gripper.joints]


def gripper_actuator_ids(sim, gripper) -> list:
    """Actuator ids of ``gripper`` (``robot.gripper[arm]``: robosuite's
    ``robot._ref_joint_gripper_actuator_indexes[arm]``)."""
    return [sim.model.actuator_name2id(a) for a in gripper.actuators]
