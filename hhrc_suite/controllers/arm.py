"""The robot arm a primitive drives: controller checks, grip-site state, contacts, action assembly."""

from __future__ import annotations

from typing import Optional

import numpy as np

from hhrc_suite.controllers import robot_indexes
from hhrc_suite.controllers.geometry import level, rot_z
from hhrc_suite.controllers.gripper_model import GripperSpec, gripper_spec


class ArmHandle:
    """One arm of ``env.robots[robot_index]`` (default: its first arm) under an OSC_POSE delta controller."""

    def __init__(self, env, robot_index: int = 0, arm: Optional[str] = None):
        self.env = env
        self.robot_index = robot_index
        self.robot = env.robots[robot_index]
        self.arm = arm if arm is not None else self.robot.arms[0]
        try:
            self.controller = self.robot.part_controllers[self.arm]
        except (AttributeError, KeyError) as err:
            raise ValueError(f"robot {type(self.robot).__name__} has no arm controller for arm {self.arm!r}") from err
        name = getattr(self.controller, "name", type(self.controller).__name__)
        if name != "OSC_POSE":
            raise TypeError(
                f"primitives need an OSC_POSE arm controller, but arm {self.arm!r} of "
                f"{type(self.robot.robot_model).__name__} uses {name}; use "
                "load_composite_controller_config(robot=...) (the default for single arms)"
            )
        if self.controller.input_type != "delta":
            raise TypeError("primitives send delta actions; the arm controller has "
                            f"input_type={self.controller.input_type!r}")
        c = self.controller
        self.scale = np.abs(np.asarray(c.output_max, float) - np.asarray(c.output_min, float)) / np.abs(
            np.asarray(c.input_max, float) - np.asarray(c.input_min, float)
        )
        self.gripper = self.robot.gripper[self.arm] if isinstance(self.robot.gripper, dict) else self.robot.gripper
        site = self.robot.eef_site_id
        self.eef_site_id = site[self.arm] if isinstance(site, dict) else site
        self.grip_dof = int(getattr(self.gripper, "dof", 1) or 0)
        # offset of this robot's actions in the env's action vector
        self.action_offset = sum(r.action_dim for r in env.robots[:robot_index])
        self._spec: Optional[GripperSpec] = None

    # ---- state --------------------------------------------------------------------------------
    @property
    def sim(self):
        return self.env.sim

    @property
    def spec(self) -> GripperSpec:
        """The gripper's measured geometry and timing (cached on the env)."""
        if self._spec is None:
            self._spec = gripper_spec(self.env, self.robot_index, self.arm)
        return self._spec

    @property
    def eef_pos(self) -> np.ndarray:
        return np.array(self.sim.data.site_xpos[self.eef_site_id])

    @property
    def eef_mat(self) -> np.ndarray:
        return np.array(self.sim.data.site_xmat[self.eef_site_id]).reshape(3, 3)

    def site_target(self, pad_pos, mat) -> np.ndarray:
        """Grip-site position that puts the pad center at ``pad_pos`` with the grip frame at ``mat``."""
        return np.asarray(pad_pos, float) - np.asarray(mat) @ self.spec.pad_offset

    def closing_dir(self, mat=None) -> np.ndarray:
        """World direction of the closing axis for grip frame ``mat`` (None: the current one)."""
        return (self.eef_mat if mat is None else np.asarray(mat)) @ self.spec.closing_axis

    def gripper_qpos_indexes(self) -> list:
        """The qpos addresses of the gripper's joints (robosuite's ``robot._ref_gripper_joint_pos_indexes[arm]``)."""
        return robot_indexes.gripper_qpos_indexes(self.sim, self.gripper)

    def gripper_actuator_ids(self) -> list:
        """The ids of the gripper's actuators (robosuite's ``robot._ref_joint_gripper_actuator_indexes[arm]``)."""
        return robot_indexes.gripper_actuator_ids(self.sim, self.gripper)

    def arm_qpos_indexes(self) -> list:
        """The qpos addresses of the robot's arm joints (robosuite's ``robot._ref_joint_pos_indexes``)."""
        return robot_indexes.arm_qpos_indexes(self.sim, self.robot)

    def gripper_qpos(self) -> np.ndarray:
        return np.array(self.sim.data.qpos[self.gripper_qpos_indexes()])

    def grip_saturated(self, share: float) -> bool:
        """Whether a force-limited gripper actuator pushes with at least ``share`` of its force limit
        (True where none is force limited: there is no harder squeeze to wait for)."""
        m, d = self.sim.model, self.sim.data  # (robosuite's model wrapper reads the raw model's arrays)
        act = self.gripper_actuator_ids()
        limited = m.actuator_forcelimited[act].astype(bool)
        if not limited.any():
            return True
        lim = np.abs(m.actuator_forcerange[act]).max(axis=1)
        return bool(np.any(limited & (np.abs(d.actuator_force[act]) >= share * lim)))

    def approach_axis(self) -> int:
        """Index of the grip-frame axis that points most nearly down."""
        return int(np.argmin(self.eef_mat[2, :]))

    def yaw(self) -> float:
        """Yaw of the grip frame's first horizontal axis (the first axis that is not the approach axis)."""
        a = self.approach_axis()
        c = self.eef_mat[:, 0 if a != 0 else 1]
        return float(np.arctan2(c[1], c[0]))

    def top_down(self, yaw: Optional[float] = None) -> np.ndarray:
        """Target grip orientation: approach axis exactly down, reference axis at ``yaw`` (None: current)."""
        a = self.approach_axis()
        lv = level(self.eef_mat, a)
        if yaw is None:
            return lv
        ref = lv[:, 0 if a != 0 else 1]
        return rot_z(yaw - float(np.arctan2(ref[1], ref[0]))) @ lv

    def robot_contacts(self, ignore=()) -> list[tuple[str, str]]:
        """(robot geom, other geom) names of contacts between this robot (arm, gripper) and anything else."""
        m, d = self.sim.model, self.sim.data
        mine = self.robot_bodies()
        out = []
        for c in d.contact[: d.ncon]:
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if (b1 in mine) == (b2 in mine):
                continue
            g_robot, g_other = (c.geom1, c.geom2) if b1 in mine else (c.geom2, c.geom1)
            n_other = m.geom_id2name(g_other)
            if n_other not in ignore:
                out.append((m.geom_id2name(g_robot), n_other))
        return out

    def robot_bodies(self) -> set:
        """Body ids of this robot's arm and gripper."""
        if getattr(self, "_bodies", None) is None:
            m = self.sim.model
            prefixes = (self.robot.robot_model.naming_prefix, self.gripper.naming_prefix)
            self._bodies = {i for i in range(m.nbody) if (m.body_id2name(i) or "").startswith(prefixes)}
        return self._bodies

    def at_joint_limit(self, margin: float = 1e-3) -> bool:
        """Whether an arm joint is at (within ``margin`` rad of) its range limit."""
        m = self.sim.model
        q = self.sim.data.qpos[self.arm_qpos_indexes()]
        ids = [m.joint_name2id(j) for j in self.robot.robot_joints]
        lim = m.jnt_range[ids]
        limited = m.jnt_limited[ids].astype(bool)
        return bool(np.any(limited & ((q <= lim[:, 0] + margin) | (q >= lim[:, 1] - margin))))

    def torque_saturation(self) -> float:
        """The largest share of its actuator's torque limit (the model's ctrlrange) that the arm
        controller asked of an arm joint at the last control step (0 before any step). Above 1 the
        robot clips the torques, and the OSC's task-space decoupling no longer holds."""
        t = getattr(self.controller, "torques", None)
        if t is None:
            return 0.0
        lo, hi = self.robot.torque_limits
        lim = np.maximum(np.abs(lo), np.abs(hi))
        t = np.asarray(t, float)
        if t.shape != lim.shape:
            return 0.0
        return float(np.max(np.abs(t) / np.maximum(lim, 1e-9)))

    # ---- actions ------------------------------------------------------------------------------
    def couple_pos_ori(self, coupled: Optional[bool] = True) -> Optional[bool]:
        """Set whether the OSC scales its wrench by the full operational-space inertia (True) or by the
        translational and rotational ones apart (robosuite's default ``uncouple_pos_ori``); returns the
        previous setting (None: the controller has no such switch; ``coupled=None`` changes nothing).
        Apart, the cross inertia between the grip site's translation and rotation is left in: a grip
        site far from the wrist in a stretched pose then moves 2-4 times slower than kp says (the
        IIWA over h1's palm: 28% of a fixed 3 cm step after 4 control steps; the Panda 48%; coupled
        both 70%, as a critically damped kp=150 gives) and a servo tuned on one arm overshoots on another."""
        c = self.controller
        if not hasattr(c, "uncoupling"):
            return None
        old = not bool(c.uncoupling)
        if coupled is not None:
            c.uncoupling = not coupled
        return old

    def action(self, dpos: np.ndarray, drot: np.ndarray, grip: float) -> np.ndarray:
        """Env action for a world-frame position / axis-angle delta (m, rad) and a gripper command."""
        if self.controller.input_ref_frame == "base" and self.controller.origin_ori is not None:
            r = np.asarray(self.controller.origin_ori)
            dpos, drot = r.T @ dpos, r.T @ drot
        arm_action = np.clip(np.concatenate([dpos, drot]) / self.scale, -1.0, 1.0)
        parts = {self.arm: arm_action}
        if self.grip_dof > 0:
            parts[f"{self.arm}_gripper"] = np.full(self.grip_dof, float(grip))
        robot_action = self.robot.create_action_vector(parts)
        full = np.zeros(self.env.action_dim)
        full[self.action_offset : self.action_offset + len(robot_action)] = robot_action
        return full
