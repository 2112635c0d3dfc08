"""The incremental observation survives copying: its numpy view is rebuilt over the copied buffer."""

import copy
import pickle

import numpy as np

from hhrc_suite.environments.symbolic import BuildSymbolicEnv
from hhrc_suite.tasks.observation import encode


def play(env, steps, seed):
    """`steps` random legal actions (or until the episode ends); returns the observations."""
    rng = np.random.default_rng(seed)
    mask, seen = env.game.legal_mask(), []
    for _ in range(steps):
        legal = mask.nonzero()[0]
        obs, _, term, trunc, info = env.step(int(legal[int(rng.random() * len(legal))]))
        seen.append(obs)
        mask = info["action_mask"]
        if term or trunc:
            break
    return np.array(seen)


def started_env():
    env = BuildSymbolicEnv()
    env.reset(seed=4)
    play(env, 3, seed=0)
    return env


def test_copied_env_keeps_its_observation_up_to_date():
    want = play(started_env(), 8, seed=1)
    assert len(want) > 2
    for copier in (copy.deepcopy, lambda e: pickle.loads(pickle.dumps(e))):
        original = started_env()
        clone = copier(original)
        np.testing.assert_array_equal(play(clone, 8, seed=1), want)
        np.testing.assert_array_equal(clone._tracker.obs, encode(clone.game, None, clone.layout))
        np.testing.assert_array_equal(play(original, 8, seed=1), want)  # the original is untouched by the copy
