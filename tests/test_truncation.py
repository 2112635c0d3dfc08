"""Failures never pay (tasks/truncation.py): the charge for an episode cut short is the Eq. (1)
cost of idling to the horizon, and no cut-short episode scores above the same episode played on."""

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.game import Game
from hhrc_suite.tasks.policies import OraclePolicy, RandomPolicy
from hhrc_suite.tasks.reward import step_reward
from hhrc_suite.tasks.truncation import game_truncation_charge, truncation_charge


def test_closed_form_is_the_sum_of_the_remaining_steps():
    for horizon in (1, 5, 17):
        for t in range(horizon + 1):
            for k in range(t + 1):
                for pos in range(3):
                    want = sum(step_reward(s, k, pos + 1) for s in range(t + 1, horizon + 1))
                    assert abs(truncation_charge(t, k, pos, horizon) - want) < 1e-9
    assert truncation_charge(9, 3, 1, 9) == 0.0 and truncation_charge(12, 3, 1, 9) == 0.0


def test_array_form_agrees_with_the_scalar_form():
    rng = np.random.default_rng(0)
    h = rng.integers(1, 30, 200)
    t = rng.integers(0, 35, 200)
    k = np.minimum(rng.integers(0, 30, 200), t)
    p = rng.integers(0, 5, 200)
    got = truncation_charge(t, k, p, h)
    assert got.shape == (200,)
    assert all(got[j] == truncation_charge(int(t[j]), int(k[j]), int(p[j]), int(h[j])) for j in range(200))


def test_charge_equals_idling_to_the_horizon():
    spec = TaskDistribution.default().sample(np.random.default_rng(1))
    profile = TaskDistribution.default().sample_profile(np.random.default_rng(1))
    game = Game(spec, profile, humans.draw_episode_uniforms(np.random.default_rng(2), spec.horizon))
    game.step(int(np.flatnonzero(game.legal_mask()[:-1])[0]))
    charge = game_truncation_charge(game)
    idled = 0.0
    while not game.over:
        idled += game.idle()[0]
    assert abs(charge - idled) < 1e-9 and charge < 0


def play(spec, profile, uniforms, policy, rng):
    """One episode; returns the return so far plus the truncation charge at every step, and the final return."""
    game = Game(spec, profile, uniforms)
    policy.reset()
    ret, cut = 0.0, []
    while not game.over:
        cut.append(ret + game_truncation_charge(game))
        a = policy.act(None, game.legal_mask(), rng, game=game)
        ret += game.step(int(a))[0]
    return cut, ret


def test_no_truncated_episode_scores_above_the_episode_played_on():
    """200 sampled tasks, random and oracle policies: cut at any step, never better than playing on."""
    dist = TaskDistribution.default()
    rng = np.random.default_rng(7)
    worse = 0
    for n in range(200):
        spec = dist.sample(rng)
        profile = dist.sample_profile(rng)
        uniforms = humans.draw_episode_uniforms(rng, spec.horizon)
        for policy in (RandomPolicy(), OraclePolicy()):
            cut, final = play(spec, profile, uniforms, policy, np.random.default_rng(n))
            assert max(cut) <= final + 1e-9, (n, cut, final)
            worse += sum(c < final - 1e-9 for c in cut[1:])
    assert worse > 0  # the charge bites: cutting an unfinished episode short costs something


def test_finished_game_is_charged_nothing():
    spec = TaskDistribution.default().sample(np.random.default_rng(3))
    game = Game(spec, TaskDistribution.default().sample_profile(np.random.default_rng(3)),
                humans.draw_episode_uniforms(np.random.default_rng(4), spec.horizon))
    rng = np.random.default_rng(0)
    policy = OraclePolicy()
    policy.reset()
    while not game.over:
        game.step(int(policy.act(None, game.legal_mask(), rng, game=game)))
    assert game_truncation_charge(game) == 0.0
