"""The color-equivariant head: permuting the colors of an observation permutes its outputs."""

import numpy as np
import pytest
import torch

from hhrc_suite.tasks import observation as ob
from hhrc_suite.training.networks import ColorEquivariantNet


def permute_colors(obs: np.ndarray, perm: np.ndarray) -> np.ndarray:
    """The observation of the same state with color c renamed perm[c]."""
    out = obs.copy()
    index = ob.color_feature_index()
    for c in range(ob.MAX_COLORS):
        out[..., index[perm[c]]] = obs[..., index[c]]
    return out


@pytest.mark.parametrize("film", [False, True])
def test_equivariant_under_color_permutations(film):
    torch.manual_seed(0)
    net = ColorEquivariantNet(ob.OBS_DIM, 3, ob.color_feature_index(), ob.global_feature_index(), (16, 16), film=film)
    if film:  # zero-initialised gains would make this the additive net
        torch.nn.init.normal_(net.gain.weight)
    rng = np.random.default_rng(0)
    obs = rng.random((5, ob.OBS_DIM)).astype(np.float32)
    z = rng.standard_normal((5, 3)).astype(np.float32)
    perm = rng.permutation(ob.MAX_COLORS)
    x = torch.as_tensor(np.concatenate([obs, z], axis=1))
    xp = torch.as_tensor(np.concatenate([permute_colors(obs, perm), z], axis=1))
    out, out_p = net(x), net(xp)
    assert out.shape == (5, ob.MAX_COLORS)
    torch.testing.assert_close(out_p[:, perm], out)
    # and it is not trivially constant across colors
    assert out.std(dim=1).min() > 0


def test_index_sets_cover_the_observation_once():
    used = np.concatenate([ob.color_feature_index().ravel(), ob.global_feature_index()])
    assert len(used) == len(set(used.tolist()))
    assert set(used.tolist()) == set(range(ob.OBS_DIM))
