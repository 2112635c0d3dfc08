"""Joint-space arm motion: a PD with gravity compensation, and a smooth ramp to a home configuration.

Returning home in joint space matters: the hand-over pose is at the edge of the Panda's reach
(elbow straight), and a pose servo keeps whatever arm configuration it finds, so a stretched arm
would stay stretched and later picks would time out.
"""

from __future__ import annotations

import mujoco
import numpy as np

JOINT_KP = 150.0  # 1/s^2: joint-space homing stiffness (critically damped)


def joint_pd_torques(sim, robot, target) -> None:
    """Overwrite ``robot``'s arm torques with a joint PD toward ``target`` (mass-matrix scaled)
    plus gravity compensation; the gripper keeps its action."""
    qi, vi = robot._ref_joint_pos_indexes, robot._ref_joint_vel_indexes
    act = robot._ref_arm_joint_actuator_indexes
    d = sim.data
    err = np.asarray(target, float) - d.qpos[qi]
    kp, kd = JOINT_KP, 2.0 * np.sqrt(JOINT_KP)
    # M[arm, arm] @ acc as (M @ v)[arm] with v zero off the arm (mj_mulM: the full nv x nv matrix of
    # mj_fullM, ~120 dofs with the blocks and hands, cost 1.5 ms a substep)
    v = np.zeros(sim.model.nv)
    v[vi] = kp * err - kd * d.qvel[vi]
    res = np.zeros(sim.model.nv)
    mujoco.mj_mulM(sim.model._model, d._data, res, v)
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
