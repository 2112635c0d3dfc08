"""``HHRCBuild``: the whole game in MuJoCo: the robot hands blocks to h1, the humans act out the rules.

A normal robosuite environment: its actions are the robot's own controller actions. The humans are
part of the environment. It holds a :class:`~hhrc_suite.tasks.game.Game` from the core; whenever a
block comes to rest upright in h1's open palm and the robot no longer grasps it (checked
physically after every control step), h1 holds it (weld) and the core decides what the humans do
(``game.step(color)``, once per delivered block). The hands then act it out
(:mod:`~hhrc_suite.environments.human_acts`: placed, refused, dropped).

Blocks are tracked one by one (``block_state``, :mod:`~hhrc_suite.environments.block_state`).
The layout (:mod:`~hhrc_suite.environments.layout`) uses the layout generator of
:func:`hhrc_suite.tasks.rng.make_rngs`, or a ``placement_initializer`` of the caller's;
``deterministic_reset`` leaves the blocks where they are (robosuite's convention).
Failures are reported in ``physical_failures`` (:mod:`~hhrc_suite.environments.failures`);
:meth:`blocks_out_of_reach` lists robot-side blocks the robot cannot pick any more.

Reward (robosuite style, from the state): the sum of the paper's Eq. (1) rewards of the game steps
resolved in the current control step (0 in most steps) times ``reward_scale``; Eq. (1) is never
positive, so ``reward_range`` is (-horizon * scale, 0). ``_check_success``: every sub-goal done.
The task is ``task_spec`` (not ``spec``: robosuite's ``GymWrapper`` sets ``env.spec = None``).
"""

from __future__ import annotations

import numpy as np
from robosuite.utils.observables import Observable

from hhrc_suite.environments.base import HHRCEnv
from hhrc_suite.environments.build_sensors import object_sensors
from hhrc_suite.environments.block_state import IN_H1, LOST, PLACED_STATE, ROBOT_SIDE
from hhrc_suite.environments.contacts import gap_and_force, geom_ids
from hhrc_suite.environments.failures import UNSTABLE, fallen_blocks, out_of_reach, sim_is_unstable
from hhrc_suite.environments.grasp_room import block_square
from hhrc_suite.environments.human_acts import act_out, return_script
from hhrc_suite.environments.human_scripts import HumanScript, ScriptRunner
from hhrc_suite.environments.lean_control import JointPD, lean_substep_control
from hhrc_suite.environments.layout import (
    TIPS_CLEAR, WIDE_HALF, BlockLayoutSampler, away_from_h1_hand, free_spot, in_reach,
    layout_half_extent, let_go_height)
from hhrc_suite.models.arenas import (
    H1_YAW, H2_REST_POS, ROBOT_BLOCK_AREA_CENTER, TABLE_FULL_SIZE, TABLE_TOP_Z,
    build_slot_positions, part_block_position)
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE, block_is_upright
from hhrc_suite.models.hand_fingers import log_hold_step
from hhrc_suite.models.scene import FINE_FLIGHT, HHRCScene
from hhrc_suite.tasks import humans
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.game import Game
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.tasks.spec import COLOR_INDEX, COLOR_NAMES, TaskSpec

HANDOVER_RADIUS = 0.06  # m: a block this close to h1's palm may be a delivery (then checked physically)
HOME_KEEP_CLEAR = 0.14  # m (xy): h1's hand and forearm this far from the gripper's home over a spot
H2_KEEP_CLEAR = 0.12  # m (xy): h1's forearm this far from h2's hand waiting at its rest spot
HOLD_PRESS = 0.003  # m: a hold weld aims this far into the palm (its sag lifted a hanging block off a stiff palm; at 2 mm a
# block carried palm down by h2 at the faster pace of 2026-12-24 touched the palm at 0.0 mm for a step, oracle task 6)
PART_XY_TOL = 0.015  # m: a block of a part this close (xy) to its place in the tower rests where it belongs
PART_Z_TOL = 0.01  # m: ... and this close in height
LEAN_SUBSTEPS = True  # between control steps, robosuite's robot control without its repeated checks (same torques)


def colors_of(spec: TaskSpec) -> list[str]:
    """One entry per block: the spec's colors in palette order."""
    return [c for c in COLOR_NAMES if c in spec.blocks for _ in range(spec.blocks[c])]


class HHRCBuild(HHRCEnv):
    """The robot hands colored blocks to h1, who passes them to h2, who builds the structure.

    Args (beyond robosuite's usual ManipulationEnv arguments):
        task: a ``TaskSpec``, a JSON path or a built-in task name (``"two-towers"``); None samples
            one from ``distribution`` (default ``TaskDistribution.default()``) with the task rng.
        distribution, split: where a task (or a missing h1 profile) is drawn from.
        simulation_timestep (float or None): physics timestep for this env only (default 0.004,
            ~1.5x faster than robosuite's 0.002 with the same success).
        layout_spacing (float): minimum block center distance of the initial layout (m).
        placement_initializer: a robosuite ``ObjectPositionSampler`` for the blocks (default: the
            layout sampler, widened for crowded tasks and clear of h1's hand).
        seed: seeds the task, humans and layout generators (``make_rngs(seed)``).

    Standalone, every ``reset`` starts a new ``Game`` (new human random numbers). The high-level
    ``hhrc/Build-v0`` instead gives its own game with :meth:`start_episode` (parity with the
    symbolic body).
    """

    def __init__(
        self,
        robots,
        task=None,
        distribution: TaskDistribution | None = None,
        split: str = "train",
        env_configuration="default",
        controller_configs=None,
        gripper_types="default",
        base_types="default",
        initialization_noise="default",
        simulation_timestep=0.004,
        layout_spacing=0.075,
        table_full_size=TABLE_FULL_SIZE,
        table_friction=(1.0, 5e-3, 1e-4),
        use_camera_obs=False,
        use_object_obs=True,
        reward_scale=1.0,
        placement_initializer=None,
        has_renderer=False,
        has_offscreen_renderer=False,
        render_camera="hhrc_overview",
        render_collision_mesh=False,
        render_visual_mesh=True,
        render_gpu_device_id=-1,
        control_freq=20,
        lite_physics=True,
        horizon=20000,
        ignore_done=False,
        hard_reset=False,
        camera_names="hhrc_overview",
        camera_heights=256,
        camera_widths=256,
        camera_depths=False,
        camera_segmentations=None,
        renderer="mjviewer",
        renderer_config=None,
        seed=None,
    ):
        from hhrc_suite.environments.symbolic import as_spec

        self.distribution = distribution or TaskDistribution.default()
        self.split = split
        self._rngs = make_rngs(seed)
        self._layout_rng = self._rngs.layout
        self.task_spec: TaskSpec = as_spec(task) if task is not None else self.distribution.sample(self._rngs.task, split)
        self._profile = None
        self._external_game: Game | None = None
        self.layout_spacing = float(layout_spacing)
        self.on_control_step = None  # callable(env) after every control step (e.g. to record frames)
        self._rebuild = False
        scene = self._make_scene(table_full_size, table_friction)
        self._clear_episode()
        super().__init__(
            robots, scene, simulation_timestep=simulation_timestep,
            table_full_size=table_full_size, table_friction=table_friction, use_object_obs=use_object_obs,
            reward_scale=reward_scale, placement_initializer=placement_initializer,
            env_configuration=env_configuration, controller_configs=controller_configs, base_types=base_types,
            gripper_types=gripper_types, initialization_noise=initialization_noise, use_camera_obs=use_camera_obs,
            has_renderer=has_renderer, has_offscreen_renderer=has_offscreen_renderer, render_camera=render_camera,
            render_collision_mesh=render_collision_mesh, render_visual_mesh=render_visual_mesh,
            render_gpu_device_id=render_gpu_device_id, control_freq=control_freq, lite_physics=lite_physics,
            horizon=horizon, ignore_done=ignore_done, hard_reset=hard_reset, camera_names=camera_names,
            camera_heights=camera_heights, camera_widths=camera_widths, camera_depths=camera_depths,
            camera_segmentations=camera_segmentations, renderer=renderer, renderer_config=renderer_config, seed=seed,
        )

    def _clear_episode(self) -> None:
        self.game: Game | None = None
        self._humans = ScriptRunner()  # ``script``: its current one
        self.block_state = np.zeros(len(self.block_colors), dtype=int)
        self.physical_failures: list[str] = []
        self.game_log: list = []  # (reward, event, block) of every game step resolved physically
        self.game_log_steps: list[int] = []  # the control step (``timestep``) each was resolved in
        self.safety_events: list[dict] = []  # human-robot contacts (environments/contacts.py), with "step"
        self.penetrations: list[float] = []  # deepest contact penetration (m) after each control step
        self.deepest_contact = (0.0, "", "")  # the episode's deepest: (m, geom, geom)
        self.deepest_by_kind: dict = {}  # the episode's deepest penetration (m) per pair of kinds ("block|table")
        self.part_blocks: list[list[int]] = [[] for _ in self.task_spec.subgoals]  # blocks h2 set on each part
        self.transfers: list[dict] = []  # every change of holder, with the receiving hand's gap and force
        self.weld_log = {"steps": 0, "no_contact": 0, "palm_down": 0, "palm_down_unpinched": 0}  # (log_hold_step)

    # ---- tasks ----------------------------------------------------------------------------------
    colors_of = staticmethod(colors_of)

    def _make_scene(self, table_full_size, table_friction) -> HHRCScene:
        self.block_colors = colors_of(self.task_spec)
        self.block_color_ids = np.array([COLOR_INDEX[c] for c in self.block_colors], dtype=int)
        self.block_state = np.zeros(len(self.block_colors), dtype=int)
        self.n_slots = len(self.task_spec.subgoals)  # one place per part (a tower per sub-goal)
        self.slot_positions = build_slot_positions(self.n_slots)
        return HHRCScene(self.block_colors, n_build_slots=self.n_slots, table_full_size=table_full_size,
                         table_friction=table_friction)

    def set_task(self, task) -> None:
        """Play ``task`` from the next reset on (rebuilds the model if its blocks or slots differ)."""
        from hhrc_suite.environments.symbolic import as_spec

        spec = as_spec(task)
        same = colors_of(spec) == self.block_colors and len(spec.subgoals) == self.n_slots
        self.task_spec = spec
        self._profile = None
        if not same:
            self.scene = self._make_scene(self.table_full_size, self.table_friction)
            self._rebuild = True

    def start_episode(self, game: Game, layout_rng: np.random.Generator):
        """Reset with a game made by the caller (``hhrc/Build-v0``) and the layout generator to use."""
        if game.spec is not self.task_spec:
            self.set_task(game.spec)
        self._external_game = game
        self._layout_rng = layout_rng
        try:
            return self.reset()
        finally:
            self._external_game = None

    def reset(self):
        if self._rebuild and not self.hard_reset:
            self.hard_reset = True
            try:
                return super().reset()
            finally:
                self.hard_reset = False
                self._rebuild = False
        self._rebuild = False
        return super().reset()

    def _new_game(self) -> Game:
        if self._profile is None:
            self._profile = self.task_spec.h1 or self.distribution.sample_profile(self._rngs.task, self.split)
        spec = self.task_spec
        return Game(spec, self._profile, humans.draw_episode_uniforms(self._rngs.humans, spec.horizon))

    @property
    def reward_range(self) -> tuple[float, float]:
        """Eq. (1) is -(t - k_i) / i >= -horizon, at most one game step a control step, never positive."""
        scale = 1.0 if self.reward_scale is None else float(self.reward_scale)
        return (-scale * float(self.task_spec.horizon), 0.0)

    # ---- queries -----------------------------------------------------------------------------------
    in_reach = staticmethod(in_reach)

    def blocks_out_of_reach(self) -> list[int]:
        """Robot-side blocks the robot can no longer pick (off the table or out of its reach)."""
        return out_of_reach(self.blocks_pos(), self.block_state)

    def neighbours(self, exclude: int) -> list[int]:
        """The blocks other than ``exclude`` on the robot's side or lost on the table (what a hand near the
        robot's area must keep clear of)."""
        return [j for j in range(len(self.blocks)) if j != exclude and self.block_state[j] in (ROBOT_SIDE, LOST)]

    def free_spot(self, exclude: int, avoid=()) -> np.ndarray:
        """A spot (x, y) of the robot's block area clear of every other robot-side block and of h1's hand:
        h1's hand and forearm clear of the gripper's home (34 contacts in an oracle episode before) and,
        where it can be, of h2's waiting hand (9 mm into h2's palm); room for the robot's fingers (a put-back
        between neighbours was pick:blocked again and again); beyond the block area where it is full.
        ``avoid``: more (xy, radius) that h1's forearm over the spot keeps clear of (``layout.free_spot``)."""
        pos, near = self.blocks_pos(), self.neighbours(exclude)
        squares = [block_square(pos[j], self.scene.block_xmat(j)) for j in near if pos[j][2] < TABLE_TOP_Z + 0.1]
        half = layout_half_extent(len(self.block_colors), self.layout_spacing)
        home = (self.home_eef_pos[:2], HOME_KEEP_CLEAR)
        return free_spot(self._layout_rng, [pos[j][:2] for j in near], avoid=[home, *avoid] if len(avoid) else home,
                         half=half, prefer=[(np.array(H2_REST_POS[:2]), H2_KEEP_CLEAR)], room=(H1_YAW, squares),
                         wide=WIDE_HALF, tips=TIPS_CLEAR)

    def let_go_height(self, spot_xy, exclude: int) -> float:
        """Block bottom over the table from which h1 lets block ``exclude`` go at ``spot_xy`` with its
        hand above the neighbours' tops (``layout.let_go_height``; 0 with its hand clear of them)."""
        pos = self.blocks_pos()
        return let_go_height(spot_xy, [pos[j][:2] for j in self.neighbours(exclude) if pos[j][2] < TABLE_TOP_Z + 0.1])

    def arm_at_home(self) -> bool:
        """The gripper is back at its home pose (within 3 cm), above every path the humans take."""
        arm = self.robots[0].arms[0]
        eef = self.sim.data.site_xpos[self.robots[0].eef_site_id[arm]]
        return float(np.linalg.norm(eef - self.home_eef_pos)) < 0.03

    @property
    def script(self) -> HumanScript | None:
        """The humans' current script (setting one keeps an earlier one's tail running beside it)."""
        return self._humans.current

    @script.setter
    def script(self, script: HumanScript | None) -> None:
        self._humans.start(script)

    @property
    def humans_busy(self) -> bool:
        """The humans act (a tail, h2 going back to rest, counts only once the game is finished)."""
        return self._humans.busy(with_tails=self.game is not None and self.game.finished)

    def hand_scripted(self, hand: str) -> bool:
        """A running script (an act or its tail) still moves ``hand``."""
        return self._humans.moves_hand(hand)

    def report_failure(self, reason: str) -> None:
        self.physical_failures.append(reason)

    # ---- the structure: a tower per sub-goal, at the place of its rank in h2's order ----------------
    def reserve_part_place(self, subgoal: int, i: int) -> np.ndarray:
        """Where h2 sets block ``i`` on the part of ``subgoal``: on top of its tower (center, world m)."""
        place = self.game.order.index(subgoal)
        target = part_block_position(self.slot_positions[place], len(self.part_blocks[subgoal]))
        self.part_blocks[subgoal].append(int(i))
        return target

    def part_places(self) -> list[np.ndarray]:
        """The places (xy) of the parts h2 has begun (a tower stands there)."""
        return [self.slot_positions[self.game.order.index(s)][:2] for s, b in enumerate(self.part_blocks) if b]

    def part_block_target(self, subgoal: int, level: int) -> np.ndarray:
        return part_block_position(self.slot_positions[self.game.order.index(subgoal)], level)

    def tallest_part(self) -> int:
        return max((len(b) for b in self.part_blocks), default=0)

    def block_rests_at(self, i: int, target) -> bool:
        """Block ``i`` upright with its center at ``target`` (xy within the slot tolerance, z within 1 cm)."""
        p = self.scene.block_pos(i)
        return (np.linalg.norm(p[:2] - target[:2]) <= PART_XY_TOL and abs(p[2] - target[2]) <= PART_Z_TOL
                and block_is_upright(self.scene.block_xmat(i)))

    def subgoals_built(self) -> list[int]:
        """Per sub-goal (spec order): blocks resting stacked where they belong, read from the physics."""
        out = []
        for s, blocks in enumerate(self.part_blocks):
            out.append(sum(1 for k, i in enumerate(blocks) if self.block_state[i] == PLACED_STATE
                           and self.block_rests_at(i, self.part_block_target(s, k))))
        return out

    def parts_standing(self) -> list[bool]:
        """Per sub-goal the core counts as done: every one of its blocks rests where it belongs."""
        built = self.subgoals_built()
        return [built[s] == len(self.part_blocks[s]) == self.task_spec.subgoals[s].size
                for s in range(len(self.part_blocks)) if self.game is not None and self.game.done[s]]

    def robot_distance(self, point) -> float:
        """Smallest distance (m) from ``point`` to the center of any geom of the robot."""
        xpos = self.sim.data.geom_xpos[self.contact_monitor.robot_geom]
        return float(np.min(np.linalg.norm(xpos - np.asarray(point), axis=1)))

    def hand_touch(self, hand: str, i: int) -> tuple[float, float]:
        """(gap in m, normal contact force in N) between ``hand`` and block ``i`` now (gap <= 0: touching)."""
        hand_geoms = geom_ids(self.sim, self.scene.drivers[hand].hand_geoms)
        return gap_and_force(self.sim, hand_geoms, geom_ids(self.sim, self.blocks[i].contact_geoms))

    def hand_touches(self, hand: str, i: int) -> bool:
        # strictly below 0: touching geoms interpenetrate (mj_geomDistance: 0.0 for a palm 1.6 mm over a block, box-box)
        return self.hand_touch(hand, i)[0] < 0.0

    def palm_touches(self, hand: str, i: int) -> bool:
        """``hand``'s palm (not a finger or the thumb brushing a side) touches block ``i`` now."""
        palm = geom_ids(self.sim, [g for g in self.scene.drivers[hand].hand_geoms if g.endswith("_palm")])
        return gap_and_force(self.sim, palm, geom_ids(self.sim, self.blocks[i].contact_geoms))[0] < 0.0

    def hand_takes(self, hand: str, i: int, source: str) -> bool:
        """A change of holder: block ``i`` to ``hand`` (from ``source``), its gap and contact force logged in ``transfers``;
        refused (False) and reported without contact: no weld across a gap (``take_without_contact:<hand>:<block>``)."""
        drv = self.scene.drivers[hand]
        gap, force = self.hand_touch(hand, i)
        if gap > 0.0 or (gap == 0.0 and force <= 0.0):  # (mj_geomDistance's 0.0 can be a gap: ``hand_touches``)
            self.report_failure(f"take_without_contact:{hand}:{self.blocks[i].name}")
            return False
        self.transfers.append({"step": int(self.timestep), "block": int(i), "from": source, "to": hand,
                               "gap_m": gap, "force_n": force, "palm_up": bool(drv.hand_xmat[2, 2] > 0)})
        drv.grasp(self.blocks[i].name, press=HOLD_PRESS)
        return True

    def _log_welds(self) -> None:  # control steps a hand held a block: with no contact, palm down, palm down unpinched
        for name, drv in self.scene.drivers.items():
            if drv.holding is not None:
                log_hold_step(self.weld_log, drv, self.hand_touches(name, [b.name for b in self.blocks].index(drv.holding)))

    def start_return(self, i: int) -> None:
        """h1 holds a block it got without a handover being counted and puts it back (no game step)."""
        if self.hand_takes("h1", i, "table"):  # refused (no contact, reported): the block stays where it lies
            self.block_state[i] = IN_H1
            self.script = return_script(self, i)

    # ---- robosuite hooks ----------------------------------------------------------------------------
    def make_placement_initializer(self):
        half = layout_half_extent(len(self.block_colors), self.layout_spacing)
        return BlockLayoutSampler(
            "BlockLayout", self.scene.blocks, ROBOT_BLOCK_AREA_CENTER, half,
            z=TABLE_TOP_Z + BLOCK_HALF_SIZE + 0.001, spacing=self.layout_spacing, rng=self._layout_rng,
            keep_out=away_from_h1_hand,
        )

    def _reset_internal(self):
        self.rng = self._layout_rng  # robot initialization noise also from the layout generator
        super()._reset_internal()
        self.arm_joint_target = None
        self._homing_skips_osc = self._grip_ctrl_constant()
        self._substep_ctrl = lean_substep_control(self.sim, self.robots) if LEAN_SUBSTEPS else None
        if LEAN_SUBSTEPS:  # HHRCEnv's drive_arm_joints with its lookups kept (by name each call: 3% of an episode)
            self.drive_arm_joints = JointPD(self.sim, self.robots[0])
        self._clear_episode()
        self.game = self._external_game if self._external_game is not None else self._new_game()
        if not self.deterministic_reset:
            if self.user_placement_initializer is None:
                self.placement_initializer.rng = self._layout_rng
            self.place_blocks()
        self.scene.reset_hands()
        self.sim.forward()
        arm = self.robots[0].arms[0]
        self.home_eef_pos = np.array(self.sim.data.site_xpos[self.robots[0].eef_site_id[arm]])

    def _setup_observables(self):
        observables = super()._setup_observables()
        if self.use_object_obs:
            for s in object_sensors(self):
                observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables

    def _pre_action(self, action, policy_step=False):
        # homing in joint space, between control steps: the arm's torques are the joint PD's and the
        # gripper's ctrl stays what its controller set at the control step, so robosuite's OSC (2/3 of a
        # substep's cost in a profile) would compute arm torques that are overwritten at once
        if not policy_step and self.arm_joint_target is not None and self._homing_skips_osc:
            self.drive_arm_joints(self.arm_joint_target)
            return
        if not policy_step and self._substep_ctrl is not None:
            self._substep_ctrl()
            if self.arm_joint_target is not None:
                self.drive_arm_joints(self.arm_joint_target)
            return
        super()._pre_action(action, policy_step)

    def _grip_ctrl_constant(self) -> bool:
        """Every part controller is an arm's or a gripper's, and no gripper interpolates its goal."""
        robot = self.robots[0]
        grippers = set(getattr(robot.composite_controller, "grippers", {}))  # "right_gripper"
        return all(name in robot.arms or name in grippers and getattr(c, "interpolator", None) is None
                   for name, c in robot.part_controllers.items())

    def step_humans(self) -> None:
        self._humans.advance(self.scene.drivers)
        self.scene.step_hands()
        for failure in self._humans.after_step():
            self.report_failure(failure)

    def _detect_handover(self) -> None:
        if (self.game is None or self.game.over or self.script is not None or self._humans.tails_running
                or self.h1.is_holding()):
            return
        pos = self.blocks_pos()
        palm = self.h1.palm_pos
        for i in np.flatnonzero(self.block_state == ROBOT_SIDE):
            if np.linalg.norm(pos[i] - palm) > HANDOVER_RADIUS:
                continue
            if self.robot_grasps(i) or not self.scene.block_resting_in_hand(self, i, "h1"):
                continue
            if not self.hand_takes("h1", i, "robot"):
                return
            self.block_state[i] = IN_H1
            color = int(self.block_color_ids[i])
            if self.game.pool[color] <= 0:  # cannot happen while blocks are tracked; report, don't hide
                self.report_failure(f"untracked_block:{self.blocks[i].name}")
                self.script = return_script(self, i)
                return
            reward, event = self.game.step(color)
            self.game_log.append((reward, event, i))
            self.game_log_steps.append(self.timestep)
            self.script = act_out(self, i, event)
            return

    def _check_sim(self) -> None:
        if sim_is_unstable(self.sim.data) and UNSTABLE not in self.physical_failures:
            self.report_failure(UNSTABLE)
        for i in fallen_blocks(self.blocks_pos(), self.block_state):
            self.block_state[i] = LOST
            self.report_failure(f"block_off_table:{self.blocks[i].name}")

    def _check_contacts(self) -> list[dict]:
        events, deepest = self.contact_monitor.scan()
        for ev in events:
            ev["step"] = int(self.timestep)
        self.safety_events.extend(events)
        self.penetrations.append(deepest)
        if deepest > self.deepest_contact[0]:
            self.deepest_contact = self.contact_monitor.deepest_pair()
        if deepest > 0.001:
            for key, depth in self.contact_monitor.depth_by_kind(0.001).items():
                self.deepest_by_kind[key] = max(self.deepest_by_kind.get(key, 0.0), depth)
        return events

    def step(self, action):
        """robosuite's step; one that starts with a block landing (in free flight, or falling onto blocks or the
        table: ``scene.blocks_landing``) at a finer timestep (``scene.fine_substeps``)."""
        with self.scene.fine_substeps(self, FINE_FLIGHT and self.scene.blocks_landing() > 0):
            return super().step(action)

    def _post_action(self, action):
        self._check_sim()
        events = self._check_contacts()
        self._log_welds()
        self._detect_handover()
        reward, done, info = super()._post_action(action)
        done = done or (self.game is not None and self.game.finished and not self.humans_busy and not self.ignore_done)
        self.done = done
        info["physical_failures"] = list(self.physical_failures)
        info["safety_events"] = events
        info["penetration_m"] = self.penetrations[-1]
        if self.on_control_step is not None:
            self.on_control_step(self)
        return reward, done, info

    def reward(self, action=None):
        """Eq. (1) rewards of the game steps resolved in this control step, times ``reward_scale``."""
        now = sum(r for (r, _, _), t in zip(self.game_log, self.game_log_steps) if t == self.timestep)
        return now * (self.reward_scale if self.reward_scale is not None else 1.0)

    def _check_success(self):
        return self.game is not None and self.game.finished
