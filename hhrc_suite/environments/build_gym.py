"""`hhrc/Build-v0`: the high-level game acted out in MuJoCo (``HHRCBuild``).

Same action space, observation space, action mask, reward, terminated / truncated, ``set_task``,
seeding and illegal-action semantics as ``hhrc/BuildSymbolic-v0`` (this class *is* a
``BuildSymbolicEnv``: it keeps the core's ``Game`` and ``ObservationTracker`` and computes
observation and reward exactly as the symbolic body does). The physics decides whether and where
things physically happen:

A step with a legal color picks a block of that color from where it lies (``block_choice.py``: the nearest reachable
one to the gripper, upright ones with room for the fingers first; a block the robot just failed to
hand over from where it still lies comes last, so a policy that asks for the same color again gets
another block of it when there is one), hands it to h1 with the OSC primitives (grasp yaw chosen
so that the open fingers and the hand keep clear of neighbouring blocks and of h1's hand; near h1's
fingers the gripper comes from above them), moves the arm back to its home joint configuration
in joint space (why: arm_homing.py) while the humans act out what the core decided
(``HHRCBuild`` calls ``game.step`` when the block physically arrives in h1's palm), and returns
when the humans are done.

``WAIT`` (the action after the colors) moves nothing: the core's wait step, no physics.

Physical failures are reported in ``info["physical_failure"]`` (a reason string, None otherwise),
never hidden and never a hang (every loop has a step budget):

- pick or hand-over failed (``pick:grasp_failed``, ``hand_over:timeout``, ...): no block reached
  h1, so the step is an idle step of the core (``Game.idle``: Eq. (1) still charges it); the
  policy may retry. A block left in h1's palm without a counted hand-over is put back by h1.
- a block knocked off the table or out of the robot's reach (``block_out_of_reach:block3``), or
  the simulation went unstable (``unstable``): the episode ends, ``truncated=True``, and the step's
  reward includes the charge for the work left undone (``info["truncation_charge"]``, the rule of
  :mod:`hhrc_suite.tasks.truncation`: Eq. (1) of every remaining step of the horizon at the current
  sub-goal's rate), so a physical failure never raises a return.

``info["physics"]`` has the primitive results (reason, steps), control steps, sim time and the
failures that HHRCBuild recorded (e.g. ``placed_off_slot``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hhrc_suite.environments.arm_homing import HomingRamp
from hhrc_suite.environments.base import check_robots
from hhrc_suite.environments.block_choice import BlockChooser
from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.human_scripts import HumanScript, Stage
from hhrc_suite.environments.layout import h1_fingertip_distance
from hhrc_suite.models.arenas import H1_YAW, HANDOVER_POS
from hhrc_suite.models.hands import yaw_quat
from hhrc_suite.environments.symbolic import BuildSymbolicEnv
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.game import WAIT
from hhrc_suite.tasks.spec import TaskSpec

HUMAN_BUDGET = 400  # control steps the arm waits at most for the humans to finish
SETTLE_BUDGET = 30  # control steps to wait for blocks to come to rest
# control steps for a pick. A 90 deg wrist turn before descending takes ~20 more than a straight pick
# (~37), and a descent between close neighbours creeps the last millimetres: at 100, 6 of 311 steps of
# the seed-0 policy on 6 held-out tasks were pick:timeout (final error 0.6-4 cm); at 160, 1.
PICK_BUDGET = 160
# control steps the gripper may take to close on the block: from fully open, both pads reach a
# centered block only at the 7th-8th step (the primitive's default of 8 left no margin, so a
# block 1.5-2 cm off-center along the closing axis (the descent overshot, or a finger nudged it),
# pushed by the first pad toward the other, was a pick:grasp_failed)
CLOSE_STEPS = 16
# block bottom above h1's palm when the gripper opens: at the primitive's 6 mm the finger tips
# touched h1's palm and index finger (human-robot contacts up to 93 N in an oracle episode); from
# 12 mm the falling block pressed 3.4 mm into the palm
RELEASE_HEIGHT = 0.009
HANDOVER_CLEARANCE = 0.05  # m: the hand-over primitive's safe height over its release pose (its default)
HOME_JOINT_SPEED = 0.08  # rad a control step: peak-ish speed of the arm's joint-space return home
HOMING_CLEAR = -0.002  # m: a way home that passes this far into the block just handed over goes up and over home first
# (a penetration: mj_geomDistance gives 0.0 for box pairs merely near each other, the Panda's fingers over its block)
NEAR_H1 = 0.12  # m: blocks this close to h1's fingertips are approached from above h1's hand ...
H1_STEPS_BACK = 0.12  # m: for a block this close to h1's fingertips h1 draws its hand back while the robot picks
# along its forearm, up (at 12 cm back and 4 cm up its fingertips were still 5 cm from a block the gripper
# came down on, and its hand and link 7 pressed them, up to 101 N, in a random-policy episode; with 9 cm,
# the Panda hand came down on h1's middle finger over a block 10 cm from the fingertips, up to 147 N)
H1_BACK_OFFSET = np.array([0.22 * np.cos(np.deg2rad(-20.0)), 0.22 * np.sin(np.deg2rad(-20.0)), 0.06])
HIGH_CLEAR = 0.16  # m: ... this high over the block (at the usual 6 cm the hand swept into h1's fingers)


class BuildEnv(BuildSymbolicEnv):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        task: TaskSpec | str | Path | None = None,
        distribution: TaskDistribution | None = None,
        split: str = "train",
        render_mode: str | None = None,
        strict: bool = False,
        robot: str = "Panda",
        camera: str = "hhrc_overview",
        width: int = 320,
        height: int = 240,
        simulation_timestep: float | None = 0.004,
        hard_reset: bool = False,
        **robosuite_kwargs,
    ):
        super().__init__(task=task, distribution=distribution, split=split, render_mode=None, strict=strict)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: None or 'rgb_array', got {render_mode!r}")
        check_robots(robot)  # at construction, not as a KeyError at the first reset
        self.render_mode = render_mode
        self.robot = robot
        self.camera = camera
        self.width, self.height = int(width), int(height)
        self.simulation_timestep = simulation_timestep
        self.hard_reset = hard_reset
        self.robosuite_kwargs = robosuite_kwargs
        self.sim_env = None
        self.on_control_step = None  # callable(sim_env) after every control step (frames for videos)
        self._truncate_reason: str | None = None

    # ---- physics ---------------------------------------------------------------------------------
    def _make_sim(self):
        import robosuite

        import hhrc_suite.environments.robosuite_envs  # noqa: F401  (registers HHRCBuild)

        offscreen = self.render_mode == "rgb_array"
        self.sim_env = robosuite.make(
            "HHRCBuild",
            robots=self.robot,
            task=self._spec,
            distribution=self.distribution,
            split=self.split,
            simulation_timestep=self.simulation_timestep,
            hard_reset=self.hard_reset,
            ignore_done=True,
            has_renderer=False,
            has_offscreen_renderer=offscreen,
            use_camera_obs=False,
            render_camera=self.camera,
            # the game's observation comes from the core, the arm's state from the sim's data: robosuite's object
            # sensors (~5% of an episode) and robot sensors (4%, py-spy 2026-12-25) sampled every control step for nothing
            **({"use_object_obs": False} | self.robosuite_kwargs),
        )
        self.sim_env.on_control_step = self._control_step_hook
        for name in self.sim_env.observation_names:
            self.sim_env.modify_observable(name, "enabled", False)

    def _control_step_hook(self, sim_env):
        if self.on_control_step is not None:
            self.on_control_step(sim_env)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = super().reset(seed=seed, options=options)  # the game, exactly as the symbolic body
        if self.sim_env is None:
            self._make_sim()
        self.sim_env.start_episode(self.game, self._rngs.layout)
        self._truncate_reason = None
        self._failures_seen = 0
        self._safety_seen = self._steps_seen = 0
        from hhrc_suite.controllers import ArmHandle

        self._arm = ArmHandle(self.sim_env)
        self.block_choice = BlockChooser(self.sim_env, self._arm)  # which block of a color, which grasp
        self._home = self._arm.eef_pos.copy()
        self._home_q = self.sim_env.arm_qpos()
        self._hold = self._arm.action(np.zeros(3), np.zeros(3), -1.0)
        info["physical_failure"] = None
        info["physics"] = self._physics_info({}, None)
        return obs, info

    def _physics_info(self, prims: dict, start_time) -> dict:
        e = self.sim_env
        return {
            "primitives": prims,
            "sim_time": float(e.cur_time),
            "step_sim_time": float(e.cur_time - start_time) if start_time is not None else 0.0,
            "control_steps": int(e.timestep),
            "failures": list(e.physical_failures[self._failures_seen :]),
            # human-robot contacts (each with its force) and the deepest penetration during this step
            "safety_events": list(e.safety_events[self._safety_seen :]),
            "max_penetration_m": float(max(e.penetrations[self._steps_seen :], default=0.0)),
            "block_state": e.block_state.copy(),
            "subgoals_built": e.subgoals_built(),  # per sub-goal: blocks resting stacked where they belong
        }

    def _wait_humans(self, budget=HUMAN_BUDGET) -> int:
        """Move the arm back to its home joint configuration (joint space, smooth ramp) and hold it
        there while the humans act. Joint space, not the OSC: a pose servo keeps whatever arm
        configuration it finds, and a stretched arm (after a hand-over at the edge of the reach)
        would stay stretched, so that later picks time out."""
        e, n = self.sim_env, 0
        ramp = HomingRamp(e.arm_qpos(), self._home_q, HOME_JOINT_SPEED)
        try:
            while (e.humans_busy or not self._arm_home()) and n < budget:
                e.arm_joint_target = ramp.target(n)
                e.step(self._hold)
                n += 1
        finally:
            e.arm_joint_target = None
        return n

    def _h1_steps_back(self, back: bool) -> None:
        """h1 draws its waiting hand back (``back``) out of the robot's way, or returns to the handover
        pose (a block lying under h1's fingers: the gripper's hand hit them, pick:blocked every try)."""
        e = self.sim_env
        n = 0
        while back and e.hand_scripted("h1") and n < 40:  # h1 still goes home in a put-down's tail
            e.step(self._hold)
            n += 1
        pose = np.array(HANDOVER_POS, float) + (H1_BACK_OFFSET if back else 0.0)
        e.script = HumanScript("h1_steps_back" if back else "h1_returns",
                               [Stage("move", {"h1": lambda: (pose, yaw_quat(H1_YAW), 12)})])
        n = 0
        while e.humans_busy and n < 40:
            e.step(self._arm.action(np.zeros(3), np.zeros(3), 1.0 if not back else -1.0))
            n += 1

    def _arm_home(self) -> bool:
        e = self.sim_env
        return (float(np.linalg.norm(self._home - self._arm.eef_pos)) < 0.03
                and float(np.max(np.abs(e.arm_qpos() - self._home_q))) < 0.05)

    def _homing_sweeps(self, block_name: str) -> bool:
        """Whether the straight joint-space path home brings the robot within HOMING_CLEAR of the block or h1's hand."""
        from hhrc_suite.controllers import joint_path_gap

        e = self.sim_env
        block = e.blocks[[b.name for b in e.blocks].index(block_name)]
        geoms = [e.sim.model.geom_name2id(g) for g in block.contact_geoms]
        # and h1's hand holding it: on the IIWA's way home its open Robotiq140's fingertip hooked h1's
        # middle finger and bent the linkage, which later sprang back at 52 rad/s (unstable)
        geoms += [e.sim.model.geom_name2id(g) for g in e.h1.hand_geoms]
        return joint_path_gap(self._arm, self._home_q, geoms) < HOMING_CLEAR

    def _settle(self, budget=SETTLE_BUDGET) -> int:
        e, n = self.sim_env, 0
        while e.blocks_speed() > 0.02 and n < budget:
            e.step(self._hold)
            n += 1
        return n

    def _lift_for_hand_over(self, grip: float = 1.0) -> dict:
        """Raise the gripper straight up to the hand-over's safe height (``clearance`` over its release
        pose), then over to its home xy at that height, before going for h1's palm: rising on a slant
        toward h1 (the primitive's own rise) the Panda hand swept h1's fingertips (20-47 N, 3 of 8 oracle
        episodes); coming from a block far to its left it swept h2's waiting fingers (18 N); and h1,
        coming back from where it stepped aside, ran into a gripper still over the block (97 N)."""
        from hhrc_suite.controllers import retreat

        e = self.sim_env
        z = e.handover_target()[2] + HANDOVER_CLEARANCE + 0.01
        eef, steps = self._arm.eef_pos, 0
        for goal in (np.array([eef[0], eef[1], max(z, eef[2])]), np.array([self._home[0], self._home[1], max(z, eef[2])])):
            if float(np.linalg.norm(goal - self._arm.eef_pos)) < 0.02:
                continue
            r = retreat(e, target_pos=goal, grip=grip, max_steps=25)
            steps += r.steps
            if not r.success:
                return {"reason": r.reason, "steps": steps}
        return {"reason": "ok", "steps": steps}

    def _act(self, color: int):
        """Pick a block of ``color`` and hand it to h1; returns (reward, event) or None, the primitives, failure."""
        from hhrc_suite.controllers import hand_over, pick, retreat

        e = self.sim_env
        prims: dict = {}
        failure = None
        n_log = len(e.game_log)
        i = self.block_choice.choose(color)
        if i is None:
            return None, prims, "no_reachable_block"
        block = e.blocks[i]
        prims["block"] = self.block_choice.block_info(i)
        xy0 = e.scene.block_pos(i)[:2].copy()
        retry = self.block_choice.failed_tries(i, xy0) % 2 == 1
        yaw, clear, shift = self.block_choice.grasp_yaw(i, other=retry)
        prims["block"].update(clearance_m=clear, other_grasp=retry)
        high = h1_fingertip_distance(xy0) < NEAR_H1
        away = h1_fingertip_distance(xy0) < H1_STEPS_BACK
        if away:
            self._h1_steps_back(True)
        r = pick(e, e.scene.block_pos(i) + shift, obj=block, yaw=yaw, max_steps=PICK_BUDGET, close_steps=CLOSE_STEPS,
                 keep_clear=e.h1.hand_geoms + e.h2.hand_geoms, **({"clear_height": HIGH_CLEAR} if high else {}))
        if away:  # the gripper (with the block) up out of the way of h1's fingers, then h1 comes back
            prims["clear_h1"] = self._lift_for_hand_over(grip=1.0 if r.success else -1.0)
            self._h1_steps_back(False)
        prims["pick"] = {"reason": r.reason, "steps": r.steps, "pos_error": r.pos_error,
                         **{k: r.info[k] for k in ("contacts", "joint_limit", "stalled", "phase_steps") if k in r.info}}
        if r.success:  # straight up to the hand-over's safe height first, on the robot's side
            prims["lift"] = self._lift_for_hand_over()
            r = hand_over(
                e, e.handover_target(), obj=block, yaw=e.handover_yaw(), release_height=RELEASE_HEIGHT,
                clearance=HANDOVER_CLEARANCE, received=lambda: len(e.game_log) > n_log,
            )
            prims["hand_over"] = {"reason": r.reason, "steps": r.steps}
            # the block may arrive in h1 a few steps after the primitive ends
            n = 0
            while len(e.game_log) == n_log and n < 6 and not e.h1.is_holding():
                e.step(self._arm.action(np.zeros(3), np.zeros(3), -1.0))
                n += 1
            if len(e.game_log) == n_log:
                failure = f"hand_over:{r.reason if not r.success else 'not_received'}"
        else:
            failure = f"pick:{r.reason}"
        r = retreat(e, height=0.06, max_steps=15)
        prims["retreat"] = {"reason": r.reason, "steps": r.steps}
        if e.h1.holding is not None and self._homing_sweeps(e.h1.holding):
            # the joint-space way home passes over the block just handed over (the IIWA's open Robotiq140
            # came down onto it and tipped it 45 deg in h1's palm; h2 then set it off its slot): up and
            # over home first, as before the hand-over
            prims["over_home"] = self._lift_for_hand_over(grip=-1.0)
        if len(e.game_log) == n_log:
            # nothing counted: a block left lying in h1's palm goes back to the robot's side
            for j in np.flatnonzero(e.block_state == ROBOT_SIDE):
                if e.check_contact(e.blocks[j], e.h1.hand_geoms) and not e.robot_grasps(j):
                    e.start_return(int(j))
                    break
        prims["humans"] = {"steps": self._wait_humans()}
        prims["settle"] = {"steps": self._settle()}
        got = e.game_log[n_log:]
        if any(blk == i for _, _, blk in got):
            self.block_choice.failed_picks.pop(i, None)
        else:  # remembered until it moves (or reaches h1): the next pick of this color tries another block
            self.block_choice.record_failure(i, xy0)
        if len(got) > 1:
            failure = failure or "extra_handover"
        if not got:
            return None, prims, failure or "hand_over:not_received"
        reward, event, _ = got[0]
        if failure is not None and failure.startswith("hand_over:"):
            prims["hand_over"]["late_arrival"] = True  # it reached h1 after all: counted, no failure
            failure = None
        return (reward, event), prims, failure

    # ---- hooks of BuildSymbolicEnv's template step -------------------------------------------------
    def _play(self, action: int, illegal: bool):
        """The step in MuJoCo: WAIT and illegal actions move nothing; a color is picked and handed to h1."""
        self._step_start, self._prims, self._failure = self.sim_env.cur_time, {}, None
        if illegal and not self.strict:
            return self.game.idle(action)
        if illegal or action == WAIT:
            return self.game.step(action)  # WAIT: nothing moves; illegal: IllegalActionError
        got, self._prims, self._failure = self._act(action)
        return self.game.idle(action) if got is None else got

    def _cut_short(self) -> bool:
        """End of episode on a lost block or a broken simulation."""
        e = self.sim_env
        lost = e.blocks_out_of_reach()
        if "unstable" in e.physical_failures[self._failures_seen :]:
            self._truncate_reason = "unstable"
        elif lost:
            self._truncate_reason = "block_out_of_reach:" + ",".join(e.blocks[i].name for i in lost)
        if self._truncate_reason:
            self._failure = self._truncate_reason
        return self._truncate_reason is not None

    def _add_step_info(self, info: dict, truncation_charge: float) -> None:
        e = self.sim_env
        info["truncation_charge"] = truncation_charge
        info["physical_failure"] = self._failure
        info["physics"] = self._physics_info(self._prims, self._step_start)
        if self._failure is None and info["physics"]["failures"]:
            info["physical_failure"] = info["physics"]["failures"][0]
        self._failures_seen = len(e.physical_failures)
        self._safety_seen, self._steps_seen = len(e.safety_events), len(e.penetrations)

    def render(self):
        if self.render_mode != "rgb_array" or self.sim_env is None:
            return None
        return self.render_frame(self.camera, self.width, self.height)

    def render_frame(self, camera: str | None = None, width: int | None = None, height: int | None = None):
        """An RGB frame (H, W, 3) uint8 from ``camera`` (needs ``render_mode="rgb_array"``)."""
        img = self.sim_env.sim.render(
            camera_name=camera or self.camera, width=width or self.width, height=height or self.height
        )
        return np.ascontiguousarray(img[::-1])

    def close(self):
        if self.sim_env is not None:
            self.sim_env.close()
            self.sim_env = None
