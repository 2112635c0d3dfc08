"""A block that falls onto another block lands within 3 mm (issue 10's penetration bound), on the block's top
or over its edge (twelfth session, landing2 helper).

Why these: MuJoCo's default block|block contact is 20 ms (10 ms in a fine flight step), 2.5-5 times softer
than the table's, so a block falling 0.6-1.1 m/s onto a neighbour sank 3.7-4.3 mm (seed 5 task 10 random,
mitten: block2 off block12, 3.73 mm at 2 ms, then onto block17 at 4 ms, 4.35 mm, because the grazing contact
with block12 at the control step's start kept that step at the env's timestep)."""

import numpy as np
import pytest
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.symbolic import as_spec
from hhrc_suite.models.arenas import TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE


def _fall_onto(env, deepest_substep_contact, offset: float, height: float, vz: float = 0.0) -> float:
    """Block 1 let fall from ``height`` (m, its bottom over block 0's top) onto block 0 at rest, ``offset`` (m)
    off block 0's centre along its x axis, starting at ``vz`` (m/s). The deepest contact (m) of any substep."""
    env.reset()
    p0 = env.scene.block_pos(0)
    p0[2] = TABLE_TOP_Z + BLOCK_HALF_SIZE
    quat = [1, 0, 0, 0]
    h = BLOCK_HALF_SIZE
    start = p0 + np.array([offset, 0.0, 2 * h + height])
    moves = {0: (p0, np.zeros(6)), 1: (start, np.array([0, 0, vz, 0, 0, 0]))}
    for i, (pos, vel) in moves.items():
        env.sim.data.set_joint_qpos(env.scene.blocks[i].joints[0], [*pos, *quat])
        env.sim.data.set_joint_qvel(env.scene.blocks[i].joints[0], vel)
    env.sim.forward()
    return deepest_substep_contact(env, 10)


@pytest.fixture(scope="module")
def env():
    e = robosuite.make("HHRCBuild", robots="Panda", task=as_spec("two-towers"), seed=0)
    yield e
    e.close()


@pytest.mark.parametrize("offset", [0.0, 0.6 * BLOCK_HALF_SIZE])
def test_a_block_falling_onto_a_block_lands_within_3_mm(env, offset, deepest_substep_contact):
    """6-6.4 cm onto its top (1.1 m/s) or over its edge: every substep within 3 mm (before: 10 ms block|block
    time constant in the fine step)."""
    depths = [_fall_onto(env, deepest_substep_contact, offset, 0.060 + 0.002 * k) for k in range(3)]
    assert max(depths) <= 0.003, np.round(np.array(depths) * 1000, 2)
