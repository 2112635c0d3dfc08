"""``reach`` and ``retreat``: move the grip site, holding the gripper command."""

from __future__ import annotations

from typing import Optional

import numpy as np

from hhrc_suite.controllers.arm import ArmHandle
from hhrc_suite.controllers.results import OnStep, PrimitiveResult
from hhrc_suite.controllers.runner import Runner

PITCHED = np.deg2rad(7.5)  # a grip frame this far off vertical (a pitched grasp: 10-40 deg) retreats as it is


def reach(
    env,
    target_pos,
    yaw: Optional[float] = None,
    target_mat: Optional[np.ndarray] = None,
    grip: float = -1.0,
    pos_tol: float = 0.01,
    ori_tol: float = 0.1,
    max_steps: int = 40,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Move the grip site to ``target_pos`` (world, m), top-down at ``yaw`` (None: keep the current
    yaw) or at ``target_mat``; ``grip`` is the gripper command held meanwhile (-1 open, +1 closed)."""
    h = ArmHandle(env, robot_index, arm)
    run = Runner(env, h, max_steps, on_step)
    mat = h.top_down(yaw) if target_mat is None else np.asarray(target_mat)
    reason, err = run.servo(target_pos, mat, grip, pos_tol, ori_tol, "reach")
    return run.result(reason, err)


def retreat(
    env,
    height: float = 0.08,
    target_pos=None,
    grip: float = -1.0,
    pos_tol: float = 0.02,
    ori_tol: float = 0.2,
    max_steps: int = 20,
    on_step: OnStep = None,
    robot_index: int = 0,
    arm: Optional[str] = None,
) -> PrimitiveResult:
    """Move away: up by ``height`` (or to ``target_pos``), keeping the orientation (top-down, or pitched
    as it is: turning a pitched gripper upright beside what it just released swings its fingers
    through it), gripper open."""
    h = ArmHandle(env, robot_index, arm)
    run = Runner(env, h, max_steps, on_step)
    goal = h.eef_pos + np.array([0.0, 0.0, height]) if target_pos is None else np.asarray(target_pos, float)
    pitched = -h.eef_mat[2, h.approach_axis()] < np.cos(PITCHED)
    reason, err = run.servo(goal, h.eef_mat if pitched else h.top_down(None), grip, pos_tol, ori_tol, "retreat")
    return run.result(reason, err)
