"""robosuite environments of hhrc_suite, and the scene builder they share.

Importing this module registers the environments with robosuite (robosuite's ``EnvMeta``
registers every ``MujocoEnv`` subclass by class name), so ``import hhrc_suite`` must come before
``robosuite.make("HHRCHandover", ...)``.

- :class:`HHRCScene` builds the arena, the two human hands (h1, h2) and N colored blocks into a
  ``ManipulationTask``, appends the hands' mocap targets and welds, and after the sim is built
  gives :class:`~hhrc_suite.models.hands.HandDriver` objects and contact / pose checks.
  It is a plain helper object (not an environment), so it is reusable by any env class here.
- :class:`HHRCHandover`: the robot picks one block from its area and hands it over to h1's
  open hand; when the robot's gripper opens and the block rests upright in the palm, h1's hand
  holds it (weld), so the hand can then carry it.

Simulation timestep: ``simulation_timestep=None`` keeps robosuite's ``macros.SIMULATION_TIMESTEP``
(0.002 s). A value (e.g. 0.004, ~1.5x faster with scripted primitives, control_freq 20 gives 12
substeps of 4 ms) is applied only while *this* env builds its model, controllers and sim
(``__init__`` and ``reset``), and the macro is restored afterwards, so other robosuite envs in the
same process are not affected.
"""

from __future__ import annotations

from collections import OrderedDict
from contextlib import contextmanager

import numpy as np
import robosuite.macros as macros
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.placement_samplers import UniformRandomSampler
from robosuite.utils.transform_utils import convert_quat

from hhrc_suite.models.arenas import (
    H1_YAW,
    H2_REST_POS,
    H2_YAW,
    HANDOVER_POS,
    ROBOT_BLOCK_AREA_CENTER,
    ROBOT_BLOCK_AREA_HALF,
    TABLE_FULL_SIZE,
    TABLE_OFFSET,
    HHRCArena,
)
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE, BlockObject
from hhrc_suite.models.hands import HandDriver, HumanHandObject, add_hand_to_world, yaw_quat
from hhrc_suite.models.palette import PALETTE

UPRIGHT_TOL = np.deg2rad(10.0)  # a block is upright when one of its axes is within this of vertical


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


def block_is_upright(xmat: np.ndarray, tol: float = UPRIGHT_TOL) -> bool:
    """True if one of the block's axes is within ``tol`` of world z (a cube has 6 resting faces)."""
    return float(np.max(np.abs(np.asarray(xmat).reshape(3, 3)[2, :]))) >= np.cos(tol)


class HHRCScene:
    """Builds and queries the HHRC scene: arena + hands h1, h2 + one block per listed color.

    Use from an env: ``_load_model``: ``self.model = scene.build(self.robots)``;
    ``_setup_references``: ``scene.setup_references(self.sim)``; ``_reset_internal``:
    ``scene.reset_hands(...)`` and place the blocks (``scene.block_sampler(rng)``);
    ``_pre_action`` (policy step): ``scene.step_hands()``.

    Args:
        block_colors (list of str): palette names, one block each (``block0``, ``block1``, ...).
        n_build_slots (int): slots marked in h2's build area.
        handover_pos (3-tuple): h1's nominal palm center at the handover.
    """

    def __init__(
        self,
        block_colors,
        n_build_slots: int = 0,
        handover_pos=HANDOVER_POS,
        table_full_size=TABLE_FULL_SIZE,
        table_friction=(1.0, 5e-3, 1e-4),
        table_offset=TABLE_OFFSET,
    ):
        block_colors = list(block_colors)
        bad = [c for c in block_colors if c not in PALETTE]
        if bad:
            raise ValueError(f"unknown block color(s) {bad}; the palette has {', '.join(PALETTE)}")
        self.block_colors = block_colors
        self.n_build_slots = int(n_build_slots)
        self.handover_pos = np.array(handover_pos, float)
        self.table_full_size = table_full_size
        self.table_friction = table_friction
        self.table_offset = np.array(table_offset, float)
        self.arena = None
        self.blocks: list[BlockObject] = []
        self.hands: dict[str, HumanHandObject] = {}
        self.drivers: dict[str, HandDriver] = {}

    # ---- model ------------------------------------------------------------------------------
    def build(self, robots) -> ManipulationTask:
        """Fresh arena, hands and blocks in a ManipulationTask (repeatable: hard resets call it)."""
        self.arena = HHRCArena(
            n_build_slots=self.n_build_slots,
            table_full_size=self.table_full_size,
            table_friction=self.table_friction,
            table_offset=self.table_offset,
            handover_pos=self.handover_pos,
        )
        self.arena.set_origin([0, 0, 0])
        self.blocks = [BlockObject(f"block{i}", color=c) for i, c in enumerate(self.block_colors)]
        self.hands = {"h1": HumanHandObject("h1", side="right"), "h2": HumanHandObject("h2", side="left")}
        rest = self.default_hand_poses()
        for name, hand in self.hands.items():
            pos, quat = rest[name]
            hand.get_obj().set("pos", " ".join(map(str, pos)))
            hand.get_obj().set("quat", " ".join(map(str, quat)))
        model = ManipulationTask(
            mujoco_arena=self.arena,
            mujoco_robots=[robot.robot_model for robot in robots],
            mujoco_objects=self.blocks + list(self.hands.values()),
        )
        for name, hand in self.hands.items():
            pos, quat = rest[name]
            add_hand_to_world(model, hand, pos, quat, blocks=self.blocks)
        return model

    def default_hand_poses(self) -> dict:
        """Nominal (pos, quat w-x-y-z) of each hand's frame: h1 at the handover, h2 at rest."""
        return {
            "h1": (self.handover_pos.copy(), yaw_quat(H1_YAW)),
            "h2": (np.array(H2_REST_POS, float), yaw_quat(H2_YAW)),
        }

    def block_sampler(self, rng, name="BlockSampler", x_half=None, y_half=None) -> UniformRandomSampler:
        """Random block placement (random yaw) in the robot's block area."""
        xh = ROBOT_BLOCK_AREA_HALF[0] - BLOCK_HALF_SIZE if x_half is None else x_half
        yh = ROBOT_BLOCK_AREA_HALF[1] - BLOCK_HALF_SIZE if y_half is None else y_half
        return UniformRandomSampler(
            name=name,
            mujoco_objects=self.blocks,
            x_range=[-xh, xh],
            y_range=[-yh, yh],
            rotation=None,
            ensure_object_boundary_in_range=False,
            ensure_valid_placement=True,
            reference_pos=(ROBOT_BLOCK_AREA_CENTER[0], ROBOT_BLOCK_AREA_CENTER[1], self.table_offset[2]),
            z_offset=0.002,
            rng=rng,
        )

    # ---- run time ------------------------------------------------------------------------------
    def setup_references(self, sim) -> None:
        """Ids and hand drivers for a (re)built sim."""
        self.sim = sim
        self.block_body_ids = [sim.model.body_name2id(b.root_body) for b in self.blocks]
        self.drivers = {name: HandDriver(sim, hand, blocks=self.blocks) for name, hand in self.hands.items()}

    def reset_hands(self, poses: dict | None = None) -> None:
        """Teleport hands to poses (default: nominal), releasing anything they hold."""
        poses = self.default_hand_poses() if poses is None else {**self.default_hand_poses(), **poses}
        for name, driver in self.drivers.items():
            for b in self.blocks:
                driver.release(b.name)
            driver.teleport(*poses[name])

    def step_hands(self) -> None:
        for driver in self.drivers.values():
            driver.step()

    def block_pos(self, i: int) -> np.ndarray:
        return np.array(self.sim.data.body_xpos[self.block_body_ids[i]])

    def block_xmat(self, i: int) -> np.ndarray:
        return np.array(self.sim.data.body_xmat[self.block_body_ids[i]]).reshape(3, 3)

    def block_resting_in_hand(self, env, i: int, hand: str = "h1", upright_tol=UPRIGHT_TOL, max_speed=0.1) -> bool:
        """Block ``i`` touches the hand, is upright, sits on the palm (within its extents), and is slow."""
        driver = self.drivers[hand]
        block = self.blocks[i]
        if not env.check_contact(block, driver.hand_geoms):
            return False
        if not block_is_upright(self.block_xmat(i), upright_tol):
            return False
        local = driver.hand_xmat.T @ (self.block_pos(i) - driver.palm_pos)
        hx, hy = driver.hand.palm_half_size
        if abs(local[0]) > hx + 0.01 or abs(local[1]) > hy + 0.01:
            return False
        if not (BLOCK_HALF_SIZE - 0.01 < local[2] < BLOCK_HALF_SIZE + 0.012):
            return False
        vel = env.sim.data.get_body_xvelp(block.root_body) - env.sim.data.get_body_xvelp(driver.hand.root_body)
        return float(np.linalg.norm(vel)) < max_speed


class HHRCHandover(ManipulationEnv):
    """Pick one block from the robot's area and hand it over to h1's open hand.

    Args (beyond robosuite's usual ManipulationEnv arguments, see ``Stack``):
        block_color (str): the block's palette color.
        handover_noise (3-tuple): half ranges (x, y, z) in m of h1's uniformly sampled palm position
            around ``HANDOVER_POS``.
        handover_yaw_noise (float): half range (rad) of h1's sampled yaw around its nominal yaw.
        hold_on_release (bool): when the block rests upright in h1's palm and the robot no longer
            grasps it, h1's hand holds it with a weld (so the hand can carry it).
        simulation_timestep (float or None): physics timestep for this env only (see module doc).
        use_object_obs, reward_scale, reward_shaping, placement_initializer: as in ``Stack``.

    Reward (like Stack): staged, un-normalized components when ``reward_shaping``:
        reach in [0, 0.25] + grasp in {0, 0.25}; lift in {0, 1} + carry in [0, 0.5] (block toward
        the palm); hand over in {0, 2}. The reward is their max; sparse: 2 on success. Scaled by
        ``reward_scale / 2``.
    """

    def __init__(
        self,
        robots,
        env_configuration="default",
        controller_configs=None,
        gripper_types="default",
        base_types="default",
        initialization_noise="default",
        block_color="red",
        handover_noise=(0.03, 0.03, 0.02),
        handover_yaw_noise=0.3,
        hold_on_release=True,
        simulation_timestep=None,
        table_full_size=TABLE_FULL_SIZE,
        table_friction=(1.0, 5e-3, 1e-4),
        use_camera_obs=False,
        use_object_obs=True,
        reward_scale=1.0,
        reward_shaping=False,
        placement_initializer=None,
        has_renderer=False,
        has_offscreen_renderer=False,
        render_camera="hhrc_overview",
        render_collision_mesh=False,
        render_visual_mesh=True,
        render_gpu_device_id=-1,
        control_freq=20,
        lite_physics=True,
        horizon=500,
        ignore_done=False,
        hard_reset=True,
        camera_names="hhrc_overview",
        camera_heights=256,
        camera_widths=256,
        camera_depths=False,
        camera_segmentations=None,
        renderer="mjviewer",
        renderer_config=None,
        seed=None,
    ):
        if block_color not in PALETTE:
            raise ValueError(f"unknown block color {block_color!r}; the palette has {', '.join(PALETTE)}")
        self.block_color = block_color
        self.handover_noise = np.array(handover_noise, float)
        self.handover_yaw_noise = float(handover_yaw_noise)
        self.hold_on_release = hold_on_release
        self.simulation_timestep = simulation_timestep
        self.table_full_size = table_full_size
        self.table_friction = table_friction
        self.table_offset = np.array(TABLE_OFFSET)
        self.reward_scale = reward_scale
        self.reward_shaping = reward_shaping
        self.use_object_obs = use_object_obs
        self.placement_initializer = placement_initializer
        self.scene = HHRCScene([block_color], n_build_slots=0, table_full_size=table_full_size, table_friction=table_friction)
        self.handover_pose = (np.array(HANDOVER_POS, float), yaw_quat(H1_YAW))
        with override_simulation_timestep(simulation_timestep):
            super().__init__(
                robots=robots,
                env_configuration=env_configuration,
                controller_configs=controller_configs,
                base_types=base_types,
                gripper_types=gripper_types,
                initialization_noise=initialization_noise,
                use_camera_obs=use_camera_obs,
                has_renderer=has_renderer,
                has_offscreen_renderer=has_offscreen_renderer,
                render_camera=render_camera,
                render_collision_mesh=render_collision_mesh,
                render_visual_mesh=render_visual_mesh,
                render_gpu_device_id=render_gpu_device_id,
                control_freq=control_freq,
                lite_physics=lite_physics,
                horizon=horizon,
                ignore_done=ignore_done,
                hard_reset=hard_reset,
                camera_names=camera_names,
                camera_heights=camera_heights,
                camera_widths=camera_widths,
                camera_depths=camera_depths,
                camera_segmentations=camera_segmentations,
                renderer=renderer,
                renderer_config=renderer_config,
                seed=seed,
            )

    def reset(self):
        with override_simulation_timestep(self.simulation_timestep):
            return super().reset()

    # ---- convenience ---------------------------------------------------------------------------
    @property
    def block(self) -> BlockObject:
        return self.scene.blocks[0]

    @property
    def h1(self) -> HandDriver:
        return self.scene.drivers["h1"]

    @property
    def h2(self) -> HandDriver:
        return self.scene.drivers["h2"]

    def handover_target(self) -> np.ndarray:
        """Where the block's center should be released: on h1's palm surface center."""
        return self.h1.palm_pos + self.h1.hand_xmat[:, 2] * BLOCK_HALF_SIZE

    def handover_yaw(self) -> float:
        """h1's hand yaw (align the block with the palm's edges)."""
        x = self.h1.hand_xmat[:, 0]
        return float(np.arctan2(x[1], x[0]))

    # ---- reward ------------------------------------------------------------------------------
    def reward(self, action=None):
        r_reach, r_lift, r_hand = self.staged_rewards()
        if self.reward_shaping:
            reward = max(r_reach, r_lift, r_hand)
        else:
            reward = 2.0 if r_hand > 0 else 0.0
        if self.reward_scale is not None:
            reward *= self.reward_scale / 2.0
        return reward

    def staged_rewards(self):
        """(reach + grasp, lift + carry, hand over) as in ``Stack.staged_rewards``."""
        block_pos = self.scene.block_pos(0)
        robot = self.robots[0]
        dist = min(np.linalg.norm(self.sim.data.site_xpos[robot.eef_site_id[arm]] - block_pos) for arm in robot.arms)
        r_reach = (1 - np.tanh(10.0 * dist)) * 0.25
        grasping = self._check_grasp(gripper=robot.gripper, object_geoms=self.block)
        if grasping:
            r_reach += 0.25
        lifted = block_pos[2] > self.table_offset[2] + 0.04
        r_lift = 1.0 if lifted else 0.0
        if lifted:
            r_lift += 0.5 * (1 - np.tanh(5.0 * np.linalg.norm(self.handover_target() - block_pos)))
        r_hand = 2.0 if self._block_handed_over(grasping) else 0.0
        return r_reach, r_lift, r_hand

    def _block_handed_over(self, grasping=None) -> bool:
        if self.h1.is_holding(self.block.name):
            return True
        if grasping is None:
            grasping = self._check_grasp(gripper=self.robots[0].gripper, object_geoms=self.block)
        return (not grasping) and self.scene.block_resting_in_hand(self, 0, "h1")

    def _check_success(self):
        """The block rests upright in h1's hand (held by its weld, or in contact and not grasped)."""
        return self._block_handed_over()

    # ---- model ------------------------------------------------------------------------------
    def _load_model(self):
        super()._load_model()
        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)
        self.model = self.scene.build(self.robots)
        if self.placement_initializer is not None:
            self.placement_initializer.reset()
            self.placement_initializer.add_objects(self.scene.blocks)
        else:
            self.placement_initializer = self.scene.block_sampler(self.rng)

    def _setup_references(self):
        super()._setup_references()
        self.scene.setup_references(self.sim)
        self.block_body_id = self.scene.block_body_ids[0]

    def _reset_internal(self):
        super()._reset_internal()
        if not self.deterministic_reset:
            # resample layouts whose block lies under h1's fingers (the gripper's body would hit them)
            for _ in range(50):
                for obj_pos, obj_quat, obj in self.placement_initializer.sample().values():
                    self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([np.array(obj_pos), np.array(obj_quat)]))
                noise = self.rng.uniform(-1.0, 1.0, size=3) * self.handover_noise
                yaw = H1_YAW + self.rng.uniform(-1.0, 1.0) * self.handover_yaw_noise
                self.handover_pose = (np.array(HANDOVER_POS, float) + noise, yaw_quat(yaw))
                self.scene.reset_hands({"h1": self.handover_pose})
                self.sim.forward()
                if self._block_clear_of_h1():
                    break
        self.scene.reset_hands({"h1": self.handover_pose})
        self.sim.forward()

    BLOCK_H1_CLEARANCE = 0.12  # m, least xy distance from the block to any of h1's collision geoms

    def _block_clear_of_h1(self) -> bool:
        ids = [self.sim.model.geom_name2id(g) for g in self.h1.hand_geoms]
        d = np.linalg.norm(self.sim.data.geom_xpos[ids, :2] - self.scene.block_pos(0)[:2], axis=1)
        return bool(d.min() >= self.BLOCK_H1_CLEARANCE)

    def _setup_observables(self):
        observables = super()._setup_observables()
        if self.use_object_obs:
            modality = "object"

            @sensor(modality=modality)
            def block_pos(obs_cache):
                return np.array(self.sim.data.body_xpos[self.block_body_id])

            @sensor(modality=modality)
            def block_quat(obs_cache):
                return convert_quat(np.array(self.sim.data.body_xquat[self.block_body_id]), to="xyzw")

            @sensor(modality=modality)
            def h1_palm_pos(obs_cache):
                return self.h1.palm_pos

            @sensor(modality=modality)
            def block_to_h1_palm(obs_cache):
                return (
                    obs_cache["h1_palm_pos"] - obs_cache["block_pos"]
                    if "h1_palm_pos" in obs_cache and "block_pos" in obs_cache
                    else np.zeros(3)
                )

            @sensor(modality=modality)
            def block_in_h1(obs_cache):
                return np.array([float(self.h1.is_holding(self.block.name))])

            arm_prefixes = self._get_arm_prefixes(self.robots[0], include_robot_name=False)
            full_prefixes = self._get_arm_prefixes(self.robots[0])
            sensors = [block_pos, block_quat, h1_palm_pos, block_to_h1_palm, block_in_h1]
            sensors += [
                self._get_obj_eef_sensor(full_pf, "block_pos", f"{arm_pf}gripper_to_block", modality)
                for arm_pf, full_pf in zip(arm_prefixes, full_prefixes)
            ]
            for s in sensors:
                observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables

    # ---- hands ------------------------------------------------------------------------------
    def _pre_action(self, action, policy_step=False):
        super()._pre_action(action, policy_step)
        if policy_step:
            self.scene.step_hands()

    def _post_action(self, action):
        if self.hold_on_release and not self.h1.is_holding():
            grasping = self._check_grasp(gripper=self.robots[0].gripper, object_geoms=self.block)
            if not grasping and self.scene.block_resting_in_hand(self, 0, "h1"):
                self.h1.grasp(self.block.name)
        return super()._post_action(action)

    def visualize(self, vis_settings):
        super().visualize(vis_settings=vis_settings)
        if vis_settings["grippers"]:
            self._visualize_gripper_to_target(gripper=self.robots[0].gripper, target=self.block)


# HHRCBuild lives in its own module; importing it here registers it with robosuite on
# ``import hhrc_suite`` (it imports HHRCScene from this module, which is fully defined by now).
from hhrc_suite.environments.build_physics import HHRCBuild  # noqa: E402,F401
