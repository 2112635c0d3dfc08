"""Shared fixtures."""

import numpy as np
import pytest
import torch


@pytest.fixture
def one_torch_thread():
    """Tiny networks run fastest on one thread (and the CI box is shared); restore afterwards."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _deepest_substep_contact(env, steps: int) -> float:
    """The deepest contact (m) of any MuJoCo substep while robosuite ``env`` holds its arm still (gripper open)
    for ``steps`` control steps (``contacts.hold_still``)."""
    from hhrc_suite.environments.contacts import hold_still
    from hhrc_suite.robosuite_internals import mj_data

    d, deepest = mj_data(env.sim), [0.0]

    def note():
        deepest[0] = max(deepest[0], -float(d.contact.dist[:d.ncon].min(initial=0.0)))

    hold_still(env, steps, note)
    return deepest[0]


@pytest.fixture
def deepest_substep_contact():
    """``(env, steps) -> m``: the deepest contact of any substep over ``steps`` held control steps (landing tests)."""
    return _deepest_substep_contact


def _block_falls_onto_block(env, offset: float, height: float, vz: float = 0.0) -> float:
    """After a reset of ``env`` (HHRCBuild), block 1 let fall from ``height`` (m, its bottom over block 0's top) onto
    block 0 resting on the table, ``offset`` (m) off block 0's centre along x, starting at ``vz`` (m/s). The deepest
    contact (m) of any substep over 10 held control steps."""
    from hhrc_suite.models.arenas import TABLE_TOP_Z
    from hhrc_suite.models.blocks import BLOCK_HALF_SIZE

    env.reset()
    p0 = env.scene.block_pos(0)
    p0[2] = TABLE_TOP_Z + BLOCK_HALF_SIZE
    start = p0 + np.array([offset, 0.0, 2 * BLOCK_HALF_SIZE + height])
    moves = {0: (p0, np.zeros(6)), 1: (start, np.array([0, 0, vz, 0, 0, 0]))}
    for i, (pos, vel) in moves.items():
        env.sim.data.set_joint_qpos(env.scene.blocks[i].joints[0], [*pos, 1, 0, 0, 0])
        env.sim.data.set_joint_qvel(env.scene.blocks[i].joints[0], vel)
    env.sim.forward()
    return _deepest_substep_contact(env, 10)


@pytest.fixture
def block_falls_onto_block():
    """``(env, offset, height, vz=0) -> m``: block 1 dropped onto block 0 on the table, the deepest substep contact
    (landing and box-box guard tests)."""
    return _block_falls_onto_block
