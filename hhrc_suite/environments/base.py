"""``HHRCEnv``: the one robosuite base class of ``HHRCHandover`` and ``HHRCBuild``.

It holds what both share: the scene (arena, hands h1 and h2, blocks; ``hhrc_suite.models.scene``),
the robot on the table, a placement initializer (the caller's, or the env's own), a per-env
simulation timestep, the hands stepped once per control step, an optional joint-space arm target
(``arm_joint_target``), and queries about blocks and hands. Subclasses add their task.

``HHRCEnv`` itself is not registered with robosuite (``HHRCEnvMeta`` skips classes that set
``abstract_env = True`` in their own body, as robocasa does for its bases).

Simulation timestep: ``simulation_timestep=None`` keeps robosuite's ``macros.SIMULATION_TIMESTEP``
(0.002 s). A value (e.g. 0.004: ~1.5x faster with the scripted primitives; control_freq 20 gives
12 substeps of 4 ms) is applied only while *this* env builds its model, controllers and sim
(``__init__`` and ``reset``); the macro is restored afterwards, so other robosuite envs in the
same process are not affected.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import robosuite.macros as macros
from robosuite.environments.base import EnvMeta
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv

from hhrc_suite.controllers.model_fixes import apply_model_fixes
from hhrc_suite.controllers import robot_indexes
from hhrc_suite.controllers.runner import check_contact
from hhrc_suite.environments.arm_homing import joint_pd_torques
from hhrc_suite.environments.contacts import ContactMonitor
from hhrc_suite.environments.lean_control import update_observables
from hhrc_suite.environments.physics_sleep import apply_sleep
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.scene import HHRCScene


@contextmanager
def override_simulation_timestep(dt: float | None):
    """Temporarily set ``robosuite.macros.SIMULATION_TIMESTEP`` (None: leave it)."""
    if dt is None:
        yield
        return
    if dt <= 0:
        raise ValueError(f"simulation timestep must be > 0, got {dt}")
    old = macros.SIMULATION_TIMESTEP
    macros.SIMULATION_TIMESTEP = float(dt)
    try:
        yield
    finally:
        macros.SIMULATION_TIMESTEP = old


def check_robots(robots) -> None:
    """A clear error for a robot name robosuite does not know (robosuite's own is a bare KeyError)."""
    from robosuite.robots import ROBOT_CLASS_MAPPING

    names = [robots] if isinstance(robots, str) else list(robots)
    bad = [r for r in names if not isinstance(r, str) or r not in ROBOT_CLASS_MAPPING]
    if bad:
        raise ValueError(f"unknown robot(s) {bad}; robosuite has {', '.join(ROBOT_CLASS_MAPPING)}")


class HHRCEnvMeta(EnvMeta):
    """robosuite's registering metaclass, except for classes marked ``abstract_env = True``."""

    def __new__(meta, name, bases, class_dict):
        if class_dict.get("abstract_env", False):
            return type.__new__(meta, name, bases, class_dict)
        return super().__new__(meta, name, bases, class_dict)


class HHRCEnv(ManipulationEnv, metaclass=HHRCEnvMeta):
    """Base of the HHRC robosuite envs (see the module doc). Subclasses implement
    ``make_placement_initializer`` and the robosuite task hooks."""

    abstract_env = True

    def __init__(self, robots, scene: HHRCScene, *, simulation_timestep, table_full_size, table_friction,
                 use_object_obs, reward_scale, placement_initializer, **robosuite_kwargs):
        check_robots(robots)
        self.scene = scene
        self.simulation_timestep = simulation_timestep
        self.table_full_size = table_full_size
        self.table_friction = table_friction
        self.table_offset = np.array(scene.table_offset)
        self.use_object_obs = use_object_obs
        self.reward_scale = reward_scale
        self.user_placement_initializer = placement_initializer  # None: the env's own sampler
        self.placement_initializer = placement_initializer
        # when set (an array of the arm's joint positions), the arm is driven in joint space toward it
        self.arm_joint_target: np.ndarray | None = None
        with override_simulation_timestep(simulation_timestep):
            super().__init__(robots=robots, **robosuite_kwargs)
            apply_model_fixes(self)  # robosuite 1.5.2's Sawyer / Robotiq85 contact defects; no-op for the Panda

    def reset(self):
        with override_simulation_timestep(self.simulation_timestep):
            return super().reset()

    def _update_observables(self, force=False):
        """robosuite's, but each observable's clock advances by the substep just run (the model's timestep), not by
        ``model_timestep``: the two are equal but within ``scene.fine_substeps``, where ``model_timestep`` only sets
        robosuite's substep count (``control_timestep / (n + 0.5)``, 2% more than the substeps' real timestep)."""
        dt = float(self.sim.model.opt.timestep)
        update_observables(self._observables.values(), dt, self._obs_cache, force)  # (lean_control)

    # ---- model ------------------------------------------------------------------------------------
    def _load_model(self):
        super()._load_model()
        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)
        self.model = self.scene.build(self.robots)
        if self.user_placement_initializer is not None:
            self.placement_initializer = self.user_placement_initializer
            self.placement_initializer.reset()
            self.placement_initializer.add_objects(self.scene.blocks)
        else:
            self.placement_initializer = self.make_placement_initializer()

    def make_placement_initializer(self):
        """The env's own block sampler over ``self.scene.blocks`` (called at every model build)."""
        raise NotImplementedError

    def _setup_references(self):
        super()._setup_references()
        self.scene.setup_references(self.sim)
        # HHRC_SLEEP (off by default): MuJoCo's sleeping islands, for the blocks only (environments/physics_sleep.py)
        apply_sleep(self.sim, self.scene.block_body_ids)
        hands = {name: d.hand_body_id for name, d in self.scene.drivers.items()}
        self.contact_monitor = ContactMonitor(self.sim, self.robots[0].robot_model.root_body, hands)

    def place_blocks(self) -> None:
        """Put the blocks where the placement initializer samples them."""
        for obj_pos, obj_quat, obj in self.placement_initializer.sample().values():
            self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([np.array(obj_pos), np.array(obj_quat)]))

    # ---- control ------------------------------------------------------------------------------------
    def _pre_action(self, action, policy_step=False):
        super()._pre_action(action, policy_step)
        if self.arm_joint_target is not None:
            self.drive_arm_joints(self.arm_joint_target)
        if policy_step:
            self.step_humans()

    def step_humans(self) -> None:
        """Once per control step, before the physics substeps: advance the hands' motions."""
        self.scene.step_hands()

    def drive_arm_joints(self, target) -> None:
        """Overwrite the arm's torques with the homing joint PD toward ``target`` (arm_homing's ``joint_pd_torques``;
        HHRCBuild uses lean_control's ``JointPD``, the same torques with its lookups kept)."""
        joint_pd_torques(self.sim, self.robots[0], target)

    def arm_qpos(self) -> np.ndarray:
        return np.array(self.sim.data.qpos[robot_indexes.arm_qpos_indexes(self.sim, self.robots[0])])

    # ---- queries ------------------------------------------------------------------------------------
    @property
    def h1(self):
        return self.scene.drivers["h1"]

    @property
    def h2(self):
        return self.scene.drivers["h2"]

    @property
    def blocks(self):
        return self.scene.blocks

    def handover_target(self) -> np.ndarray:
        """Where a block's center should be released: on h1's palm surface center."""
        return self.h1.palm_pos + self.h1.hand_xmat[:, 2] * BLOCK_HALF_SIZE

    def handover_yaw(self) -> float:
        """h1's hand yaw (align the block with the palm's edges)."""
        x = self.h1.hand_xmat[:, 0]
        return float(np.arctan2(x[1], x[0]))

    def blocks_pos(self) -> np.ndarray:
        return np.array(self.sim.data.body_xpos[self.scene.block_body_ids])

    def blocks_speed(self) -> float:
        v = [np.linalg.norm(self.sim.data.get_body_xvelp(b.root_body)) for b in self.blocks]
        return float(max(v, default=0.0))

    def check_contact(self, geoms_1, geoms_2=None) -> bool:
        return check_contact(self.sim, geoms_1, geoms_2)  # robosuite's, vectorised (controllers.runner)

    def robot_grasps(self, i: int) -> bool:
        """Both finger pads of the robot's gripper on block ``i``."""
        return bool(self._check_grasp(gripper=self.robots[0].gripper, object_geoms=self.blocks[i]))

    def robot_touches(self, i: int) -> bool:
        """Any contact between the robot's gripper and block ``i``."""
        gripper = self.robots[0].gripper
        gripper = gripper[self.robots[0].arms[0]] if isinstance(gripper, dict) else gripper
        return self.check_contact(gripper, self.blocks[i])
