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
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE


@pytest.fixture(scope="module")
def env():
    e = robosuite.make("HHRCBuild", robots="Panda", task=as_spec("two-towers"), seed=0)
    yield e
    e.close()


@pytest.mark.parametrize("offset", [0.0, 0.6 * BLOCK_HALF_SIZE])
def test_a_block_falling_onto_a_block_lands_within_3_mm(env, offset, block_falls_onto_block):
    """6-6.4 cm onto its top (1.1 m/s) or over its edge: every substep within 3 mm (before: 10 ms block|block
    time constant in the fine step)."""
    depths = [block_falls_onto_block(env, offset, 0.060 + 0.002 * k) for k in range(3)]
    assert max(depths) <= 0.003, np.round(np.array(depths) * 1000, 2)
