"""``HHRCHandover``: the robot picks one block from its area and hands it over to h1's open hand.

When the robot's gripper opens and the block rests upright in the palm, h1's hand holds it (weld),
so the hand can then carry it. A short robosuite task in the style of ``Stack``.
"""

from __future__ import annotations

import numpy as np
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.transform_utils import convert_quat

from hhrc_suite.environments.base import HHRCEnv
from hhrc_suite.models.arenas import H1_YAW, HANDOVER_POS, TABLE_FULL_SIZE
from hhrc_suite.models.blocks import BlockObject
from hhrc_suite.models.hands import yaw_quat
from hhrc_suite.models.palette import PALETTE
from hhrc_suite.models.scene import HHRCScene


class HHRCHandover(HHRCEnv):
    """Pick one block from the robot's area and hand it over to h1's open hand.

    Args (beyond robosuite's usual ManipulationEnv arguments, see ``Stack``):
        block_color (str): the block's palette color.
        handover_noise (3-tuple): half ranges (x, y, z) in m of h1's uniformly sampled palm position
            around ``HANDOVER_POS``.
        handover_yaw_noise (float): half range (rad) of h1's sampled yaw around its nominal yaw.
        hold_on_release (bool): when the block rests upright in h1's palm and the robot no longer
            grasps it, h1's hand holds it with a weld (so the hand can carry it).
        simulation_timestep (float or None): physics timestep for this env only (see ``environments.base``).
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
        self.reward_shaping = reward_shaping
        self.handover_pose = (np.array(HANDOVER_POS, float), yaw_quat(H1_YAW))
        scene = HHRCScene([block_color], n_build_slots=0, table_full_size=table_full_size,
                          table_friction=table_friction)
        super().__init__(
            robots, scene, simulation_timestep=simulation_timestep, table_full_size=table_full_size,
            table_friction=table_friction, use_object_obs=use_object_obs, reward_scale=reward_scale,
            placement_initializer=placement_initializer, env_configuration=env_configuration,
            controller_configs=controller_configs, base_types=base_types, gripper_types=gripper_types,
            initialization_noise=initialization_noise, use_camera_obs=use_camera_obs, has_renderer=has_renderer,
            has_offscreen_renderer=has_offscreen_renderer, render_camera=render_camera,
            render_collision_mesh=render_collision_mesh, render_visual_mesh=render_visual_mesh,
            render_gpu_device_id=render_gpu_device_id, control_freq=control_freq, lite_physics=lite_physics,
            horizon=horizon, ignore_done=ignore_done, hard_reset=hard_reset, camera_names=camera_names,
            camera_heights=camera_heights, camera_widths=camera_widths, camera_depths=camera_depths,
            camera_segmentations=camera_segmentations, renderer=renderer, renderer_config=renderer_config, seed=seed,
        )

    @property
    def reward_range(self) -> tuple[float, float]:
        """Staged or sparse rewards lie in [0, 1] times ``reward_scale`` ([0, 2] unscaled)."""
        return (0.0, 2.0) if self.reward_scale is None else (0.0, float(self.reward_scale))

    # ---- convenience ---------------------------------------------------------------------------
    @property
    def block(self) -> BlockObject:
        return self.scene.blocks[0]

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
    def make_placement_initializer(self):
        return self.scene.block_sampler(self.rng)

    def _setup_references(self):
        super()._setup_references()
        self.block_body_id = self.scene.block_body_ids[0]

    def _reset_internal(self):
        super()._reset_internal()
        if not self.deterministic_reset:
            # resample layouts whose block lies under h1's fingers (the gripper's body would hit them)
            for _ in range(50):
                self.place_blocks()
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
