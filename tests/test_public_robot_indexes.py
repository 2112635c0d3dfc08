"""The controllers read the robot's gripper and arm indices from robosuite's public names (``controllers.robot_indexes``,
``ArmHandle.gripper_qpos_indexes`` / ``gripper_actuator_ids`` / ``arm_qpos_indexes``: the gripper model's ``joints`` /
``actuators`` and ``robot.robot_joints`` looked up in the model), not from robosuite's private ``robot._ref_*`` attributes. Here they must equal those private
attributes on real robosuite environments, so a robosuite release that changes either side is caught."""

import numpy as np
import pytest
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.controllers.arm import ArmHandle
from hhrc_suite.controllers import robot_indexes
from hhrc_suite.controllers.runner import GripHold


def private_indexes(robot, arm):
    return (list(robot._ref_gripper_joint_pos_indexes[arm]), list(robot._ref_joint_gripper_actuator_indexes[arm]),
            list(robot._ref_joint_pos_indexes))


CASES = [("Lift", "Panda", {}), ("Lift", "Jaco", {}), ("Lift", "IIWA", {"gripper_types": "Robotiq140Gripper"}),
         ("Lift", "Sawyer", {}), ("HHRCBuild", "Panda", {"task": "two-towers", "seed": 0})]


@pytest.mark.parametrize("env_name,robot,kwargs", CASES, ids=[f"{e}-{r}" for e, r, _ in CASES])
def test_public_indexes_equal_robosuites_private_ones(env_name, robot, kwargs):
    env = robosuite.make(env_name, robots=robot, has_renderer=False, has_offscreen_renderer=False,
                         use_camera_obs=False, **kwargs)
    try:
        env.reset()
        arm = ArmHandle(env)
        grip_q, grip_act, arm_q = private_indexes(arm.robot, arm.arm)
        assert grip_q and grip_act and len(arm_q) == 7
        assert arm.gripper_qpos_indexes() == grip_q
        assert arm.gripper_actuator_ids() == grip_act
        assert arm.arm_qpos_indexes() == arm_q
        assert robot_indexes.arm_qvel_indexes(env.sim, arm.robot) == list(arm.robot._ref_joint_vel_indexes)
        assert robot_indexes.arm_actuator_ids(env.sim, arm.robot) == list(arm.robot._ref_arm_joint_actuator_indexes)
        for a in arm.robot.arms:  # every arm's gripper, as model_fixes reads them
            assert robot_indexes.gripper_qpos_indexes(env.sim, arm.robot.gripper[a]) == list(
                arm.robot._ref_gripper_joint_pos_indexes[a])
        # the readings built on them: the same numbers as through the private indices
        np.testing.assert_array_equal(arm.gripper_qpos(), env.sim.data.qpos[grip_q])
        np.testing.assert_array_equal(arm.gripper_qpos(), arm.robot.get_gripper_joint_positions(arm.arm))
        m = env.sim.model._model
        assert GripHold(None, arm).can_hold == (hasattr(arm.gripper, "current_action")
                                                and bool(np.all(m.actuator_forcelimited[grip_act])))
    finally:
        env.close()
