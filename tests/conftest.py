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
