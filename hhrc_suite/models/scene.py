"""The HHRC scene: arena, the two human hands (h1, h2) and N colored blocks, assembled into a
robosuite ``ManipulationTask`` (robosuite keeps its tasks under ``models/`` too).

:class:`HHRCScene` is a plain helper (not an environment): an env builds the model with it in
``_load_model`` and, once the sim exists, moves the hands and asks it about contacts and poses.
"""

from __future__ import annotations

import os
from contextlib import contextmanager

import mujoco
import numpy as np
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.placement_samplers import UniformRandomSampler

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
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE, UPRIGHT_TOL, BlockObject, block_is_upright
from hhrc_suite.models.hands import HandDriver, HumanHandObject, add_hand_to_world, yaw_quat
from hhrc_suite.models.palette import PALETTE
from hhrc_suite.robosuite_internals import mj_data, mj_model

# HHRC_FINE_FLIGHT=0: every control step at the env's timestep, a block in free flight too (before 2026-12-24, eleventh)
FINE_FLIGHT = os.environ.get("HHRC_FINE_FLIGHT", "1") == "1"
FLIGHT_SPLIT = 2  # a control step that starts with a block in free flight runs at 1/FLIGHT_SPLIT of the timestep
# a block touching only blocks or the table and falling faster than this is still landing (a fall that grazed a
# neighbour on its way: seed 5 task 10 random, mitten, block2 off block12 onto block17 at 0.5 m/s; twelfth session)
FALL_SPEED = 0.3  # m/s; h1's fumbles meet the table at 0.9-1.2 m/s


def asleep_bodies(sim, body_ids) -> set:
    """Those of ``body_ids`` asleep now (none where MuJoCo's sleeping is off in ``sim``'s model:
    environments/physics_sleep.py)."""
    m, bit = mj_model(sim), getattr(mujoco.mjtEnableBit, "mjENBL_SLEEP", None)  # MuJoCo < 3.9: no sleeping
    if bit is None or not m.opt.enableflags & int(bit):
        return set()
    ids = np.asarray(body_ids, dtype=int)
    return set(ids[mj_data(sim).body_awake[ids] == int(mujoco.mjtSleepState.mjS_ASLEEP)].tolist())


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
        m = mj_model(sim)
        self._block_geom = np.isin(m.geom_bodyid, self.block_body_ids)
        names = [m.geom(g).name for g in range(m.ngeom)]
        # what a falling block meets
        self._landing_geom = self._block_geom | np.array([n == "table_collision" for n in names])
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

    def blocks_in_flight(self) -> int:
        """How many blocks touch nothing now (free flight: a fumbled block falling, a block let go over a
        palm or a tower), by the sim's contact list."""
        return len(set(self.block_body_ids) - self._blocks_touching())

    def _blocks_touching(self) -> set:
        """Body ids of the blocks in at least one contact now (the sim's contact list), and those asleep (HHRC_SLEEP:
        resting, their contacts left out of the list)."""
        d = mj_data(self.sim)
        g = np.concatenate([d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon]])
        touching = set(mj_model(self.sim).geom_bodyid[g[self._block_geom[g]]].tolist())
        return touching | asleep_bodies(self.sim, self.block_body_ids)

    def blocks_landing(self) -> int:
        """How many blocks are in free flight (``blocks_in_flight``) or falling (downward faster than
        ``FALL_SPEED``) touching nothing but blocks and the table: a fall that grazed a neighbour first is
        still a landing (held blocks touch a hand or the gripper, so they never count here)."""
        d, m = mj_data(self.sim), mj_model(self.sim)
        g1, g2 = d.contact.geom1[:d.ncon], d.contact.geom2[:d.ncon]
        touching = self._blocks_touching()
        other = np.concatenate([g2[self._block_geom[g1] & ~self._landing_geom[g2]],
                                g1[self._block_geom[g2] & ~self._landing_geom[g1]]])
        held = set(m.geom_bodyid[other].tolist())  # bodies touching something else (a hand, the gripper): never falling
        n, jacp, qvel = 0, np.zeros((3, m.nv)), self.sim.data.qvel
        for b in self.block_body_ids:
            if b not in touching:
                n += 1
            elif b not in held:  # robosuite's get_body_xvelp(name)[2], by body id (no name lookups)
                jacp[:] = 0.0
                mujoco.mj_jacBody(m, d, jacp, None, b)
                n += int(np.dot(jacp, qvel)[2] < -FALL_SPEED)
        return n

    @contextmanager
    def fine_substeps(self, env, on: bool = True):
        """Within it, ``env`` (a robosuite env) steps its physics at 1/``FLIGHT_SPLIT`` of its timestep (the same
        control step, ``FLIGHT_SPLIT`` times the substeps). Why: MuJoCo finds a contact only once two geoms
        overlap, so a block falling at v meets the table up to v * dt deep in its first substep whatever the
        contact's stiffness (at dt 4 ms, 1.0-1.2 m/s: 3.4-3.9 mm, h1's fumbles). The table's and the blocks'
        contact time constants are 2 substeps (MuJoCo's refsafe floor) within it: the table 8 -> 4 ms, the blocks'
        MuJoCo default 20 -> 4 ms (twelfth session: at 10 ms a block falling 1.1 m/s onto a block sank 3.1 mm),
        so the table or a neighbour stops the block within a few substeps. Outside it the blocks keep MuJoCo's
        defaults (the arms' grasps rely on them). ``env.model_timestep`` within it only sets robosuite's substep count;
        an env whose observables advance by it rather than by the model's timestep (HHRCEnv's do) samples them
        every 49 ms of sim time instead of 50 (``tests/test_observable_clock.py``)."""
        m = mj_model(self.sim)
        dt, loop_dt = float(m.opt.timestep), env.model_timestep
        solref = m.geom_solref[self._landing_geom, 0].copy()
        if on:  # robosuite loops int(control_timestep / model_timestep) times (12 at 4 ms): exactly FLIGHT_SPLIT x that
            n = int(env.control_timestep / loop_dt) * FLIGHT_SPLIT
            m.opt.timestep, env.model_timestep = dt / FLIGHT_SPLIT, env.control_timestep / (n + 0.5)
            m.geom_solref[self._landing_geom, 0] = 2 * dt / FLIGHT_SPLIT  # MuJoCo's refsafe floor, 2 substeps
        try:
            yield
        finally:
            m.opt.timestep, env.model_timestep = dt, loop_dt
            m.geom_solref[self._landing_geom, 0] = solref

    def block_pos(self, i: int) -> np.ndarray:
        return np.array(self.sim.data.body_xpos[self.block_body_ids[i]])

    def block_xmat(self, i: int) -> np.ndarray:
        return np.array(self.sim.data.body_xmat[self.block_body_ids[i]]).reshape(3, 3)

    def block_resting_in_hand(self, env, i: int, hand: str = "h1", upright_tol=UPRIGHT_TOL, max_speed=0.1) -> bool:
        """Block ``i`` touches the hand, is upright, sits on the palm (within its extents), and is slow.

        ``env``: the robosuite env that owns the sim (for its ``check_contact``)."""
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
        vel = self.sim.data.get_body_xvelp(block.root_body) - self.sim.data.get_body_xvelp(driver.hand.root_body)
        return float(np.linalg.norm(vel)) < max_speed
