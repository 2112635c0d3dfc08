"""``HHRCBuild``: the whole game in MuJoCo: the robot hands blocks to h1, the humans act out the rules.

A normal robosuite environment: its actions are the robot's own controller actions. The humans are
part of the environment. It holds a :class:`~hhrc_suite.tasks.game.Game` from the core; whenever a
block comes to rest upright in h1's open palm and the robot no longer grasps it (checked
physically after every control step), h1 holds it (weld) and the core decides what the humans do
(``game.step(color)``, once per delivered block). The hands then act it out with scripted,
budgeted min-jerk motions (:class:`HumanScript`):

- PLACED: h1 carries the block to the pass point; h2 comes palm-down from above, takes it (weld
  switch), carries it to its build slot ``event.build_slot`` and sets it down there;
- REFUSED: h1 turns its hand over and sets the block down on a free spot of the robot's block area;
- DROPPED: h1 turns its hand over above a free spot of the robot's side and lets go from
  ``DROP_HEIGHT``: the block falls and lies where it lands (the robot picks it from there).

Blocks are tracked one by one (``block_state``: robot side, in h1, in h2, placed, lost). Block
placement uses the *layout* generator of :func:`hhrc_suite.tasks.rng.make_rngs` (never the humans'),
so the game's random numbers do not depend on the physics.

Failures are reported, never hidden: ``physical_failures`` (a list of reason strings, newest last)
gets ``unstable`` (non-finite state or huge velocities), ``block_off_table:<block>`` (a block fell
below the table top), ``human_timeout`` (a script ran past its budget), ``placed_off_slot:<block>``
(h2's block did not end up in its slot). :meth:`blocks_out_of_reach` lists robot-side blocks the
robot cannot pick any more.

Reward (robosuite style): the sum of the paper's Eq. (1) rewards of the game steps resolved in this
control step (0 in most steps) times ``reward_scale``. ``_check_success``: every sub-goal done.
"""

from __future__ import annotations

from collections import OrderedDict

import mujoco
import numpy as np
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.utils.observables import Observable, sensor
from robosuite.utils.placement_samplers import ObjectPositionSampler
from robosuite.utils.transform_utils import convert_quat, quat2mat

from hhrc_suite.models.arenas import (
    H1_YAW,
    H2_REST_POS,
    H2_YAW,
    HANDOVER_POS,
    ROBOT_BLOCK_AREA_CENTER,
    ROBOT_BLOCK_AREA_HALF,
    TABLE_FULL_SIZE,
    TABLE_OFFSET,
    TABLE_TOP_Z,
    build_slot_positions,
)
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.models.hands import PALM_TOP_Z, _quat_mul, yaw_quat
from hhrc_suite.tasks import humans
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.game import DROPPED, PLACED, REFUSED, Game
from hhrc_suite.tasks.observation import OBS_DIM, encode
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.tasks.spec import COLOR_INDEX, COLOR_NAMES, MAX_COLORS, TaskSpec

from hhrc_suite.environments.robosuite_envs import HHRCScene, block_is_upright, override_simulation_timestep

# where a block is in the game
ROBOT_SIDE, IN_H1, IN_H2, PLACED_STATE, LOST = range(5)
BLOCK_STATE_NAMES = ("robot_side", "in_h1", "in_h2", "placed", "lost")

FLIP = np.array([0.0, 1.0, 0.0, 0.0])  # 180 deg about the hand's own x axis: palm down
PASS_POS = np.array([0.17, -0.02, 0.99])  # h1's palm center where h2 takes the block
DROP_HEIGHT = 0.06  # m, block bottom above the table when h1 lets go of a dropped block
CARRY_HEIGHT = 0.07  # m, block bottom above the table while carried to a spot
FLIP_Z = TABLE_TOP_Z + 0.20  # m, h1's hand origin at least this high while it turns palm up over the blocks
MIN_SPACING = 0.085  # m, center distance a free spot keeps from every other block
MAX_SPEED = 50.0  # m/s or rad/s: any dof faster than this means the simulation blew up
# where the robot can still pick a block: (x range, y range) in world m, z below top + this
REACH_X = (-0.40, 0.06)
REACH_Y = (-0.36, 0.36)
REACH_Z_ABOVE = 0.12
JOINT_KP = 150.0  # 1/s^2: joint-space homing stiffness (critically damped)
# h1's fingertips while it waits at the handover pose: a segment across the tips (world xy), 11 cm
# in front of its palm center (the tips curl back a little). The robot cannot pick a block lying
# closer to it than H1_KEEP_OUT (its hand, coming down over the block, catches on h1's fingers:
# pick:timeout, again and again), so no block is laid out or put back there.
_H1_FWD = np.array([np.cos(H1_YAW), np.sin(H1_YAW)])
_H1_LEFT = np.array([-np.sin(H1_YAW), np.cos(H1_YAW)])
H1_FINGERTIPS = tuple(np.array(HANDOVER_POS[:2]) + 0.11 * _H1_FWD + s * 0.03 * _H1_LEFT for s in (-1.0, 1.0))
H1_KEEP_OUT = 0.075  # m, block center to h1's fingertip segment


def h1_fingertip_distance(xy) -> float:
    """Distance (m, in xy) from ``xy`` to h1's fingertips at the handover pose."""
    a, b = H1_FINGERTIPS
    p = np.asarray(xy, float)[:2]
    t = float(np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * (b - a))))


def near_h1_hand(xy) -> bool:
    """True where a block would lie too close to h1's waiting hand for the robot to pick it."""
    return h1_fingertip_distance(xy) < H1_KEEP_OUT


def away_from_h1_hand(xy) -> np.ndarray:
    """``xy`` (one point or an (n, 2) array) moved straight away from h1's fingertips to
    ``H1_KEEP_OUT`` where it lies closer (elsewhere as is)."""
    p = np.array(xy, float)[..., :2]
    a, b = H1_FINGERTIPS
    t = np.clip((p - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    q = a + t[..., None] * (b - a)
    d = np.linalg.norm(p - q, axis=-1, keepdims=True)
    u = np.where(d > 1e-9, (p - q) / np.maximum(d, 1e-9), _H1_FWD)  # on the tips: toward the robot
    return np.where(d < H1_KEEP_OUT, q + H1_KEEP_OUT * u, p)


def palm_down(yaw: float) -> np.ndarray:
    return _quat_mul(yaw_quat(yaw), FLIP)


class BlockLayoutSampler(ObjectPositionSampler):
    """Uniform random block positions and yaws in a rectangle, at least ``spacing`` apart.

    Rejection sampling with a budget (``tries`` draws per block); when the budget runs out the
    block goes to the best spot seen (largest clearance), so sampling never hangs or fails on a
    crowded task. Blocks closer than ``spacing`` are then pushed apart (deterministic relaxation
    steps, no random numbers): on crowded tasks the best spots left about half the blocks closer
    than 6.5 cm to a neighbour, where the robot's fingers often failed to get around them.
    ``keep_out`` (optional): xy (a point or an (n, 2) array) -> xy moved out of a zone no block may
    lie in (identity outside it; draws inside are never used). Uses the generator given as ``rng``
    (the layout generator).
    """

    def __init__(self, name, mujoco_objects, center, half, z, spacing=0.07, tries=300, rng=None, keep_out=None):
        self.center = np.asarray(center, float)
        self.half = np.asarray(half, float)
        self.z = float(z)
        self.spacing = float(spacing)
        self.tries = int(tries)
        self.keep_out = keep_out
        super().__init__(name, mujoco_objects=mujoco_objects, ensure_object_boundary_in_range=False,
                         ensure_valid_placement=True, rng=rng)

    def sample(self, fixtures=None, reference=None, on_top=True):
        placed = OrderedDict()
        points = [np.asarray(p[0][:2]) for p in (fixtures or {}).values()]
        for obj in self.mujoco_objects:
            best, best_d = self.center, -1.0
            for _ in range(self.tries):
                xy = self.center + self.rng.uniform(-1.0, 1.0, 2) * self.half
                if self.keep_out is not None and np.any(self.keep_out(xy) != xy):
                    continue
                d = min((np.linalg.norm(xy - p) for p in points), default=np.inf)
                if d > best_d:
                    best, best_d = xy, d
                if d >= self.spacing:
                    break
            yaw = self.rng.uniform(0.0, 2 * np.pi)
            quat = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
            placed[obj.name] = (None, quat, obj)
            points.append(best)
        n_fixed = len(points) - len(placed)
        xy = self._spread(np.array(points, float).reshape(-1, 2), n_fixed)[n_fixed:]
        for (name, (_, quat, obj)), p in zip(list(placed.items()), xy):
            placed[name] = ((float(p[0]), float(p[1]), self.z), quat, obj)
        return placed

    def _spread(self, p: np.ndarray, n_fixed: int, iters: int = 300) -> np.ndarray:
        """Push points closer than ``spacing`` apart (the first ``n_fixed`` stay), within the
        rectangle and out of ``keep_out``."""
        lo, hi = self.center - self.half, self.center + self.half
        for _ in range(iters):
            d = p[:, None, :] - p[None, :, :]
            r = np.linalg.norm(d, axis=2)
            np.fill_diagonal(r, np.inf)
            over = np.clip(self.spacing - r, 0.0, None)
            if over.max(initial=0.0) < 5e-4:
                break
            push = (d / np.maximum(r, 1e-9)[..., None] * (0.5 * over)[..., None]).sum(axis=1)
            push[:n_fixed] = 0.0
            p = p.copy()
            p[n_fixed:] = np.clip(p[n_fixed:] + push[n_fixed:], lo, hi)
            if self.keep_out is not None:
                p[n_fixed:] = self.keep_out(p[n_fixed:])
        return p


class Stage:
    """One stage of a human script: start some hand motions, wait for them, then do ``then()``.

    ``moves``: {hand: callable() -> (pos, quat, steps)} evaluated when the stage starts (targets
    depend on where things are then). ``until``: extra condition to end the stage, waited for at
    most ``max_wait`` steps after the motions end (then the stage ends anyway).
    """

    def __init__(self, name, moves=None, then=None, until=None, min_wait=0, max_wait=0):
        self.name, self.moves, self.then = name, moves or {}, then
        self.until, self.min_wait, self.max_wait = until, int(min_wait), int(max_wait)

    def budget(self) -> int:
        return 2 + self.max_wait + self.min_wait + 40 * len(self.moves)


class HumanScript:
    """A budgeted sequence of :class:`Stage` s, advanced once per control step."""

    def __init__(self, name, stages, block=None):
        self.name, self.stages, self.block = name, list(stages), block
        self.k = 0
        self.steps = 0
        self.budget = sum(s.budget() for s in self.stages) + 10
        self._started = False
        self._waited = 0
        self._moving: list = []
        self.failed: str | None = None

    @property
    def done(self) -> bool:
        return self.k >= len(self.stages) or self.failed is not None

    def advance(self, env) -> None:
        """Called before the hands are stepped in a control step."""
        if self.done:
            return
        self.steps += 1
        if self.steps > self.budget:
            self.failed = "human_timeout"
            return
        stage = self.stages[self.k]
        if not self._started:
            self._started, self._waited = True, 0
            self._moving = []
            for hand, target in stage.moves.items():
                pos, quat, steps = target()
                env.scene.drivers[hand].move_to(pos, quat, steps=steps)
                self._moving.append(env.scene.drivers[hand])

    def after_step(self, env) -> None:
        """Called after the hands were stepped: end the stage if its motions are done."""
        if self.done or not self._started:
            return
        stage = self.stages[self.k]
        if not all(d.done for d in self._moving):
            return
        self._waited += 1
        if self._waited <= stage.min_wait:
            return
        if stage.until is not None and not stage.until() and self._waited <= stage.min_wait + stage.max_wait:
            return
        if stage.then is not None:
            stage.then()
        self.k += 1
        self._started = False


class HHRCBuild(ManipulationEnv):
    """The robot hands colored blocks to h1, who passes them to h2, who builds the structure.

    Args (beyond robosuite's usual ManipulationEnv arguments):
        task: a ``TaskSpec``, a JSON path or a built-in task name (``"two-towers"``); None samples
            one from ``distribution`` (default ``TaskDistribution.default()``) with the task rng.
        distribution, split: where a task (or a missing h1 profile) is drawn from.
        simulation_timestep (float or None): physics timestep for this env only (default 0.004,
            ~1.5x faster than robosuite's 0.002 with the same success).
        layout_spacing (float): minimum block center distance of the initial layout (m).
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
        self.spec: TaskSpec = as_spec(task) if task is not None else self.distribution.sample(self._rngs.task, split)
        self._profile = None
        self._external_game: Game | None = None
        self.game: Game | None = None
        self.simulation_timestep = simulation_timestep
        self.layout_spacing = float(layout_spacing)
        self.table_full_size = table_full_size
        self.table_friction = table_friction
        self.table_offset = np.array(TABLE_OFFSET)
        self.reward_scale = reward_scale
        self.use_object_obs = use_object_obs
        self.on_control_step = None  # callable(env) after every control step (e.g. to record frames)
        self._make_scene()
        self._rebuild = False
        self.script: HumanScript | None = None
        self.block_state = np.zeros(len(self.block_colors), dtype=int)
        self.physical_failures: list[str] = []
        # when set (an array of the arm's joint positions), the arm is driven in joint space toward it
        # (PD + gravity compensation, overriding the arm controller's torques; the gripper keeps its action)
        self.arm_joint_target: np.ndarray | None = None
        self.game_log: list = []  # (reward, event) of every game step resolved physically
        self._step_reward = 0.0
        with override_simulation_timestep(simulation_timestep):
            super().__init__(
                robots=robots, env_configuration=env_configuration, controller_configs=controller_configs,
                base_types=base_types, gripper_types=gripper_types, initialization_noise=initialization_noise,
                use_camera_obs=use_camera_obs, has_renderer=has_renderer, has_offscreen_renderer=has_offscreen_renderer,
                render_camera=render_camera, render_collision_mesh=render_collision_mesh,
                render_visual_mesh=render_visual_mesh, render_gpu_device_id=render_gpu_device_id,
                control_freq=control_freq, lite_physics=lite_physics, horizon=horizon, ignore_done=ignore_done,
                hard_reset=hard_reset, camera_names=camera_names, camera_heights=camera_heights,
                camera_widths=camera_widths, camera_depths=camera_depths, camera_segmentations=camera_segmentations,
                renderer=renderer, renderer_config=renderer_config, seed=seed,
            )

    # ---- tasks ----------------------------------------------------------------------------------
    @staticmethod
    def colors_of(spec: TaskSpec) -> list[str]:
        """One entry per block: the spec's colors in palette order."""
        return [c for c in COLOR_NAMES if c in spec.blocks for _ in range(spec.blocks[c])]

    def _make_scene(self):
        self.block_colors = self.colors_of(self.spec)
        self.block_color_ids = np.array([COLOR_INDEX[c] for c in self.block_colors], dtype=int)
        self.n_slots = self.spec.min_steps
        self.slot_positions = build_slot_positions(self.n_slots)
        self.scene = HHRCScene(self.block_colors, n_build_slots=self.n_slots, table_full_size=self.table_full_size,
                               table_friction=self.table_friction)

    def set_task(self, task) -> None:
        """Play ``task`` from the next reset on (rebuilds the model if its blocks or slots differ)."""
        from hhrc_suite.environments.symbolic import as_spec

        spec = as_spec(task)
        same = self.colors_of(spec) == self.block_colors and spec.min_steps == self.n_slots
        self.spec = spec
        self._profile = None
        if not same:
            self._make_scene()
            self.block_state = np.zeros(len(self.block_colors), dtype=int)
            self._rebuild = True

    def start_episode(self, game: Game, layout_rng: np.random.Generator):
        """Reset with a game made by the caller (``hhrc/Build-v0``) and the layout generator to use."""
        if game.spec is not self.spec:
            self.set_task(game.spec)
        self._external_game = game
        self._layout_rng = layout_rng
        try:
            return self.reset()
        finally:
            self._external_game = None

    def reset(self):
        with override_simulation_timestep(self.simulation_timestep):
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
            self._profile = self.spec.h1 or self.distribution.sample_profile(self._rngs.task, self.split)
        return Game(self.spec, self._profile, humans.draw_episode_uniforms(self._rngs.humans, self.spec.horizon))

    # ---- convenience ------------------------------------------------------------------------------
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
        x = self.h1.hand_xmat[:, 0]
        return float(np.arctan2(x[1], x[0]))

    def blocks_pos(self) -> np.ndarray:
        return np.array(self.sim.data.body_xpos[self.scene.block_body_ids])

    def robot_grasps(self, i: int) -> bool:
        return bool(self._check_grasp(gripper=self.robots[0].gripper, object_geoms=self.blocks[i]))

    def in_reach(self, pos) -> bool:
        return (REACH_X[0] <= pos[0] <= REACH_X[1] and REACH_Y[0] <= pos[1] <= REACH_Y[1]
                and TABLE_TOP_Z - 0.01 < pos[2] < TABLE_TOP_Z + REACH_Z_ABOVE)

    def blocks_out_of_reach(self) -> list[int]:
        """Robot-side blocks the robot can no longer pick (off the table or out of its reach)."""
        pos = self.blocks_pos()
        return [i for i in range(len(self.blocks)) if self.block_state[i] in (ROBOT_SIDE, LOST) and not self.in_reach(pos[i])]

    def blocks_speed(self) -> float:
        v = [np.linalg.norm(self.sim.data.get_body_xvelp(b.root_body)) for b in self.blocks]
        return float(max(v, default=0.0))

    def free_spot(self, exclude: int) -> np.ndarray:
        """A spot (x, y) of the robot's block area clear of every other block and of h1's hand
        (layout rng, budgeted)."""
        pos = self.blocks_pos()
        others = [pos[j][:2] for j in range(len(self.blocks)) if j != exclude and self.block_state[j] in (ROBOT_SIDE, LOST)]
        center = np.array(ROBOT_BLOCK_AREA_CENTER, float)
        half = np.array(ROBOT_BLOCK_AREA_HALF, float) - BLOCK_HALF_SIZE
        best, best_d = center, -1.0
        for _ in range(300):
            xy = center + self._layout_rng.uniform(-1.0, 1.0, 2) * half
            if near_h1_hand(xy):
                continue
            d = min((np.linalg.norm(xy - p) for p in others), default=np.inf)
            if d > best_d:
                best, best_d = xy, d
            if d >= MIN_SPACING:
                break
        return best

    # ---- human scripts -----------------------------------------------------------------------------
    def _hand_origin_for(self, hand: str, block: int, block_center, quat) -> np.ndarray:
        """Hand-frame origin that puts the held ``block``'s center at ``block_center`` with hand at ``quat``."""
        drv = self.scene.drivers[hand]
        eq = drv.hold_eq[self.blocks[block].name]
        relpos = np.array(self.sim.model._model.eq_data[eq, 3:6])
        return np.asarray(block_center, float) - quat2mat(convert_quat(quat, to="xyzw")) @ relpos

    def _robot_let_go(self, i: int):
        gripper = self.robots[0].gripper
        gripper = gripper[self.robots[0].arms[0]] if isinstance(gripper, dict) else gripper
        return lambda: not self.check_contact(gripper, self.blocks[i])

    def _script_put_down(self, i: int, spot_xy, drop: bool, name: str) -> HumanScript:
        """h1 turns its hand over above ``spot_xy`` and sets block ``i`` down (or lets it fall)."""
        q_up, q_down = yaw_quat(H1_YAW), palm_down(H1_YAW)
        home = np.array(HANDOVER_POS, float)
        bottom = DROP_HEIGHT if drop else 0.003
        over = np.array([spot_xy[0], spot_xy[1], TABLE_TOP_Z + BLOCK_HALF_SIZE + max(CARRY_HEIGHT, bottom)])
        at = np.array([spot_xy[0], spot_xy[1], TABLE_TOP_Z + BLOCK_HALF_SIZE + bottom])

        def let_go():
            self.h1.release(self.blocks[i].name)
            self.block_state[i] = ROBOT_SIDE

        def settled_check():
            p = self.scene.block_pos(i)
            if p[2] < TABLE_TOP_Z - 0.02:
                self._fail(f"block_off_table:{self.blocks[i].name}")

        stages = [
            Stage("robot_lets_go", until=self._robot_let_go(i), min_wait=3, max_wait=30),
            Stage("lift", {"h1": lambda: (self.h1.target_pos + np.array([0, 0, 0.07]), q_up, 8)}),
            Stage("turn_over", {"h1": lambda: (self._hand_origin_for("h1", i, over, q_down), q_down, 20)}),
        ]
        if not drop:
            stages.append(Stage("lower", {"h1": lambda: (self._hand_origin_for("h1", i, at, q_down), q_down, 10)}))

        def high_over():
            p = self.h1.target_pos
            return np.array([p[0], p[1], max(p[2] + 0.07, FLIP_Z)])

        stages += [
            Stage("let_go", then=let_go, min_wait=1),
            # up high before turning palm up: mid-turn the thumb and fingers reach ~8 cm below the
            # hand's origin, and turning while moving home swept blocks out of the block area
            Stage("rise", {"h1": lambda: (high_over(), q_down, 10)}),
            Stage("turn_up", {"h1": lambda: (self.h1.target_pos.copy(), q_up, 10)}),
            Stage("return", {"h1": lambda: (home, q_up, 14)},
                  until=lambda: self.blocks_speed() < 0.02, max_wait=30, then=settled_check),
        ]
        return HumanScript(name, stages, block=i)

    def _script_place(self, i: int, slot: int) -> HumanScript:
        """h1 brings block ``i`` to the pass point; h2 takes it from above and sets it in ``slot``."""
        q1_up = yaw_quat(H1_YAW)
        q2_up, q2_down = yaw_quat(H2_YAW), palm_down(H2_YAW)
        home1, rest2 = np.array(HANDOVER_POS, float), np.array(H2_REST_POS, float)
        slot_pos = self.slot_positions[slot]
        grip_gap = BLOCK_HALF_SIZE + PALM_TOP_Z + 0.003  # h2's origin above the block center when it takes it

        def above_block(h):
            return lambda: (self.scene.block_pos(i) + np.array([0, 0, grip_gap + h]), q2_down, 16 if h > 0 else 8)

        def pass_pose():
            return (PASS_POS, q1_up, 16)

        def h2_over_pass():
            c = PASS_POS + quat2mat(convert_quat(q1_up, to="xyzw")) @ self._rel(i, "h1")
            return (c + np.array([0, 0, grip_gap + 0.06]), q2_down, 16)

        def take():
            self.h1.release(self.blocks[i].name)
            self.h2.grasp(self.blocks[i].name)
            self.block_state[i] = IN_H2

        def set_down():
            self.h2.release(self.blocks[i].name)
            self.block_state[i] = PLACED_STATE

        def check():
            p = self.scene.block_pos(i)
            if np.linalg.norm(p[:2] - slot_pos[:2]) > 0.015 or not block_is_upright(self.scene.block_xmat(i)):
                self._fail(f"placed_off_slot:{self.blocks[i].name}")

        over = slot_pos + np.array([0, 0, CARRY_HEIGHT])
        at = slot_pos + np.array([0, 0, 0.002])
        stages = [
            Stage("robot_lets_go", until=self._robot_let_go(i), min_wait=3, max_wait=30),
            Stage("to_pass", {"h1": pass_pose, "h2": h2_over_pass}),
            Stage("h2_reaches", {"h2": above_block(0.0)}),
            Stage("take", then=take, min_wait=1),
            Stage("h2_lifts", {"h2": lambda: (self.h2.target_pos + np.array([0, 0, 0.06]), q2_down, 6),
                               "h1": lambda: (home1, q1_up, 16)}),
            Stage("carry", {"h2": lambda: (self._hand_origin_for("h2", i, over, q2_down), q2_down, 16)}),
            Stage("lower", {"h2": lambda: (self._hand_origin_for("h2", i, at, q2_down), q2_down, 10)}),
            Stage("set_down", then=set_down, min_wait=1),
            Stage("rise", {"h2": lambda: (self.h2.target_pos + np.array([0, 0, 0.06]), q2_down, 6)}),
            Stage("rest", {"h2": lambda: (rest2, q2_up, 14), "h1": lambda: (home1, q1_up, 2)}, then=check),
        ]
        return HumanScript("place", stages, block=i)

    def _rel(self, i: int, hand: str) -> np.ndarray:
        drv = self.scene.drivers[hand]
        return np.array(self.sim.model._model.eq_data[drv.hold_eq[self.blocks[i].name], 3:6])

    def start_return(self, i: int) -> None:
        """h1 holds a block it got without a handover being counted and puts it back (no game step)."""
        self.h1.grasp(self.blocks[i].name)
        self.block_state[i] = IN_H1
        self.script = self._script_put_down(i, self.free_spot(i), drop=False, name="return")

    def _act_out(self, i: int, event) -> HumanScript:
        if event.outcome == PLACED:
            return self._script_place(i, event.build_slot)
        if event.outcome == REFUSED:
            return self._script_put_down(i, self.free_spot(i), drop=False, name="refuse")
        if event.outcome == DROPPED:
            return self._script_put_down(i, self.free_spot(i), drop=True, name="drop")
        raise ValueError(f"event outcome {event.outcome_name!r}: nothing to act out")

    @property
    def humans_busy(self) -> bool:
        return self.script is not None and not self.script.done

    def _fail(self, reason: str) -> None:
        self.physical_failures.append(reason)

    # ---- robosuite hooks ----------------------------------------------------------------------------
    def _load_model(self):
        super()._load_model()
        xpos = self.robots[0].robot_model.base_xpos_offset["table"](self.table_full_size[0])
        self.robots[0].robot_model.set_base_xpos(xpos)
        self.model = self.scene.build(self.robots)
        n = len(self.block_colors)
        # the blue patch, widened for crowded tasks (area grows with the number of blocks)
        scale = max(1.0, np.sqrt(n * self.layout_spacing**2 / (4 * ROBOT_BLOCK_AREA_HALF[0] * ROBOT_BLOCK_AREA_HALF[1])))
        half = np.array(ROBOT_BLOCK_AREA_HALF) * np.array([min(scale, 1.4), min(scale, 1.6)]) - BLOCK_HALF_SIZE
        self.placement_initializer = BlockLayoutSampler(
            "BlockLayout", self.scene.blocks, ROBOT_BLOCK_AREA_CENTER, half,
            z=TABLE_TOP_Z + BLOCK_HALF_SIZE + 0.001, spacing=self.layout_spacing, rng=self._layout_rng,
            keep_out=away_from_h1_hand,
        )

    def _setup_references(self):
        super()._setup_references()
        self.scene.setup_references(self.sim)

    def _reset_internal(self):
        self.rng = self._layout_rng  # robot initialization noise also from the layout generator
        super()._reset_internal()
        self.arm_joint_target = None
        self.game = self._external_game if self._external_game is not None else self._new_game()
        self.script = None
        self.block_state = np.zeros(len(self.block_colors), dtype=int)
        self.physical_failures = []
        self.game_log = []
        self._step_reward = 0.0
        self.placement_initializer.rng = self._layout_rng
        for obj_pos, obj_quat, obj in self.placement_initializer.sample().values():
            self.sim.data.set_joint_qpos(obj.joints[0], np.concatenate([np.array(obj_pos), np.array(obj_quat)]))
        self.scene.reset_hands()
        self.sim.forward()

    def _setup_observables(self):
        observables = super()._setup_observables()
        if not self.use_object_obs:
            return observables
        modality = "object"
        ids = lambda: self.scene.block_body_ids  # noqa: E731  (rebuilt on a hard reset)

        @sensor(modality=modality)
        def blocks_pos(obs_cache):
            return np.array(self.sim.data.body_xpos[ids()]).ravel()

        @sensor(modality=modality)
        def blocks_quat(obs_cache):
            q = np.array(self.sim.data.body_xquat[ids()])
            return q[:, [1, 2, 3, 0]].ravel()  # x-y-z-w, robosuite's convention

        @sensor(modality=modality)
        def blocks_color(obs_cache):
            out = np.zeros((len(self.block_color_ids), MAX_COLORS))
            out[np.arange(len(self.block_color_ids)), self.block_color_ids] = 1.0
            return out.ravel()

        @sensor(modality=modality)
        def blocks_state(obs_cache):
            out = np.zeros((len(self.block_state), len(BLOCK_STATE_NAMES)))
            out[np.arange(len(self.block_state)), self.block_state] = 1.0
            return out.ravel()

        @sensor(modality=modality)
        def game_state(obs_cache):
            return encode(self.game) if self.game is not None else np.zeros(OBS_DIM, np.float32)

        @sensor(modality=modality)
        def h1_palm_pos(obs_cache):
            return self.h1.palm_pos

        @sensor(modality=modality)
        def h2_palm_pos(obs_cache):
            return self.h2.palm_pos

        for s in (blocks_pos, blocks_quat, blocks_color, blocks_state, game_state, h1_palm_pos, h2_palm_pos):
            observables[s.__name__] = Observable(name=s.__name__, sensor=s, sampling_rate=self.control_freq)
        return observables

    # ---- joint-space arm motion -------------------------------------------------------------------
    def arm_qpos(self) -> np.ndarray:
        return np.array(self.sim.data.qpos[self.robots[0]._ref_joint_pos_indexes])

    def _joint_space_control(self) -> None:
        """Overwrite the arm's torques with a joint PD (mass-matrix scaled) plus gravity compensation."""
        robot = self.robots[0]
        qi, vi = robot._ref_joint_pos_indexes, robot._ref_joint_vel_indexes
        act = robot._ref_arm_joint_actuator_indexes
        d = self.sim.data
        err = np.asarray(self.arm_joint_target, float) - d.qpos[qi]
        m = np.zeros((self.sim.model.nv, self.sim.model.nv))
        mujoco.mj_fullM(self.sim.model._model, m, d._data.qM)
        mass = m[np.ix_(vi, vi)]
        kp, kd = JOINT_KP, 2.0 * np.sqrt(JOINT_KP)
        torque = mass @ (kp * err - kd * d.qvel[vi]) + d.qfrc_bias[vi]
        lo, hi = self.sim.model.actuator_ctrlrange[act].T
        d.ctrl[act] = np.clip(torque, lo, hi)

    def _pre_action(self, action, policy_step=False):
        super()._pre_action(action, policy_step)
        if self.arm_joint_target is not None:
            self._joint_space_control()
        if policy_step:
            self._step_reward = 0.0
            if self.script is not None:
                self.script.advance(self)
            self.scene.step_hands()
            if self.script is not None:
                self.script.after_step(self)
                if self.script.failed:
                    self._fail(self.script.failed)
                    self.script.failed = None
                    self.script.k = len(self.script.stages)
                if self.script.done:
                    self.script = None

    def _detect_handover(self) -> None:
        if self.game is None or self.game.over or self.script is not None or self.h1.is_holding():
            return
        pos = self.blocks_pos()
        palm = self.h1.palm_pos
        for i in np.flatnonzero(self.block_state == ROBOT_SIDE):
            if np.linalg.norm(pos[i] - palm) > 0.06:
                continue
            if self.robot_grasps(i) or not self.scene.block_resting_in_hand(self, i, "h1"):
                continue
            self.h1.grasp(self.blocks[i].name)
            self.block_state[i] = IN_H1
            color = int(self.block_color_ids[i])
            if self.game.pool[color] <= 0:  # cannot happen while blocks are tracked; report, don't hide
                self._fail(f"untracked_block:{self.blocks[i].name}")
                self.script = self._script_put_down(i, self.free_spot(i), drop=False, name="return")
                return
            reward, event = self.game.step(color)
            self.game_log.append((reward, event, i))
            self._step_reward += reward
            self.script = self._act_out(i, event)
            return

    def _check_sim(self) -> None:
        d = self.sim.data
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()) or np.abs(d.qvel).max() > MAX_SPEED:
            if "unstable" not in self.physical_failures:
                self._fail("unstable")
        z = self.blocks_pos()[:, 2]
        for i in np.flatnonzero((z < TABLE_TOP_Z - 0.03) & (self.block_state != LOST)):
            self.block_state[i] = LOST
            self._fail(f"block_off_table:{self.blocks[i].name}")

    def _post_action(self, action):
        self._check_sim()
        self._detect_handover()
        reward, done, info = super()._post_action(action)
        done = done or (self.game is not None and self.game.finished and not self.humans_busy and not self.ignore_done)
        self.done = done
        info["physical_failures"] = list(self.physical_failures)
        if self.on_control_step is not None:
            self.on_control_step(self)
        return reward, done, info

    def reward(self, action=None):
        return self._step_reward * (self.reward_scale if self.reward_scale is not None else 1.0)

    def _check_success(self):
        return self.game is not None and self.game.finished
