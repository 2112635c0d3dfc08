"""Playing episodes of the pure-Python game with a baseline policy."""

from __future__ import annotations

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.game import Game
from hhrc_suite.tasks.observation import encode
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.tasks.spec import TaskSpec


def new_game(spec: TaskSpec, humans_rng: np.random.Generator) -> Game:
    if spec.h1 is None:
        raise ValueError("h1: the spec has no profile; sample one (TaskDistribution.sample_profile)")
    return Game(spec, spec.h1, humans.draw_episode_uniforms(humans_rng, spec.horizon))


def play(spec: TaskSpec, policy, humans_rng: np.random.Generator, policy_rng: np.random.Generator) -> float:
    """Return of one episode of `policy` on `spec`."""
    game = new_game(spec, humans_rng)
    policy.reset()
    total = 0.0
    while not game.over:
        action = policy.act(encode(game), game.legal_mask(), policy_rng, game=game)
        reward, _ = game.step(action)
        total += reward
    return total


def mean_return(spec: TaskSpec, policy, episodes: int, seed: int) -> float:
    rngs = make_rngs(seed)
    return float(np.mean([play(spec, policy, rngs.humans, rngs.layout) for _ in range(episodes)]))
