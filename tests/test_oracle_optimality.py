"""Nothing beats the exact oracle: exact policy values where a policy reads only the game state, a paired
Monte-Carlo check (same humans' numbers as the oracle's own episodes) everywhere else.

Task 133 of the test region (seed 0) is where the unpaired check once "confirmed" the greedy oracle
above the exact one (-125.2 against -165.9, z = 3.66): h2's order coin there moves a return from
about -57 to about -350, and those 150 episodes drew the other order 35 times instead of about 56.
The greedy oracle's exact value there is -168.96, below the exact oracle's.
"""

import numpy as np
import pytest

from hhrc_suite.tasks import TaskDistribution, TaskSpec
from hhrc_suite.tasks.episode import play
from hhrc_suite.tasks.game import DROPPED, MISPASSED
from hhrc_suite.tasks.planner import (ExactOraclePolicy, beats_oracle, expected_optimal_return, oracle_returns,
                                      policy_value)
from hhrc_suite.tasks.policies import OraclePolicy
from hhrc_suite.tasks.rng import make_rngs


def offending_task():
    return TaskDistribution.named("hhrc-v1").sample_many(np.random.default_rng(0), 134, "test")[133]


def every_trait_tasks(n, seed=0, max_steps=9):
    """Test-region tasks where every h1 mistake, the order coin and a dislike are all in play."""
    dist, rng, out = TaskDistribution.named("hhrc-v1"), np.random.default_rng(seed), []
    while len(out) < n:
        t = dist.sample(rng, "test")
        p = t.h1
        if (t.min_steps <= max_steps and p.hesitate > 0 and p.fatigue > 0 and p.mispass > 0 and p.confusion != 0
                and p.drop_repeat != p.drop_switch and t.h2.disliked and t.h2.alt_order != t.order):
            out.append(t)
    return out


def exact_oracle_choice():
    oracle = ExactOraclePolicy()
    return lambda game: oracle.planner(game.spec, game.profile, game.order).best_actions(game.key())


def test_the_exact_value_is_the_exact_value_of_its_policy_in_the_game():
    # the planner's model (Rules) against the Game's own branches, over the order coin, no sampling
    for spec in [offending_task(), *every_trait_tasks(3, seed=1)]:
        assert policy_value(spec, exact_oracle_choice()) == pytest.approx(expected_optimal_return(spec), abs=1e-9)


def test_the_greedy_oracle_is_exactly_below_the_exact_one():
    greedy = OraclePolicy()
    for spec in [offending_task(), *every_trait_tasks(5, seed=2)]:
        assert policy_value(spec, greedy.best_actions) <= expected_optimal_return(spec) + 1e-9


def test_the_paired_check_is_not_fooled_by_the_order_coin():
    spec = offending_task()
    value = expected_optimal_return(spec)
    rngs = make_rngs(90_133)
    greedy = np.array([play(spec, OraclePolicy(), rngs.humans, rngs.layout) for _ in range(150)])
    unpaired_z = (greedy.mean() - value) / (greedy.std(ddof=1) / np.sqrt(len(greedy)))
    assert unpaired_z > 1.96  # the run that fooled the old check
    assert not beats_oracle(greedy, oracle_returns(spec, 150, 90_133))[1]


class Clairvoyant:
    """Told the episode's future numbers (it steps a copy of the game): it should beat the oracle."""

    def __init__(self):
        self.oracle = ExactOraclePolicy()

    def reset(self):
        pass

    def act(self, obs, mask, rng, game=None):
        # one step of lookahead on the true numbers, then the oracle's values: E[max] >= max E
        planner = self.oracle.planner(game.spec, game.profile, game.order)
        best, best_q = None, -np.inf
        for action in np.flatnonzero(mask):
            child = game.copy()
            reward, _ = child.step(int(action))
            q = reward + planner.value(child.key())
            if q > best_q:
                best, best_q = int(action), q
        return best


def test_the_paired_check_flags_a_policy_that_does_beat_the_oracle():
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/confused-helper.json")
    rngs = make_rngs(3)
    cheat = np.array([play(spec, Clairvoyant(), rngs.humans, rngs.layout) for _ in range(40)])
    assert beats_oracle(cheat, oracle_returns(spec, 40, 3))[1]


def test_pruning_wait_where_fatigue_does_not_matter_loses_nothing():
    from hhrc_suite.tasks import H1Profile
    from hhrc_suite.tasks.planner import Rules, TablePlanner

    for spec in every_trait_tasks(3, seed=3, max_steps=7):
        p = spec.h1
        for h1 in (H1Profile(p.drop_repeat, p.drop_switch, hesitate=p.hesitate, mispass=p.mispass, fatigue=-0.5,
                             confusion=p.confusion),
                   H1Profile(p.drop_repeat, p.drop_switch, mispass=p.mispass, confusion=p.confusion)):
            pruned, full = Rules(spec, h1, spec.order), Rules(spec, h1, spec.order, all_waits=True)
            assert not pruned.waiting_matters
            assert TablePlanner(pruned).value(pruned.start()) == pytest.approx(
                TablePlanner(full).value(full.start()), abs=1e-9)
