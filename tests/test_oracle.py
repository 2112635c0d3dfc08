"""The exact oracle: its transition function is the Game's, its value is the optimum (nothing beats it)."""

import numpy as np
import pytest

from hhrc_suite.tasks import Game, H1Profile, RandomPolicy, TaskDistribution, TaskSpec
from hhrc_suite.tasks.episode import mean_return, play
from hhrc_suite.tasks.game import WAIT
from hhrc_suite.tasks.planner import ExactOraclePolicy, ExactPlanner, Rules, expected_optimal_return, order_prior
from hhrc_suite.tasks.policies import OraclePolicy, context_free_policies
from hhrc_suite.tasks.rng import make_rngs

NEW_H1 = H1Profile(0.1, 0.3, hesitate=0.1, mispass=0.08, fatigue=0.8, confusion=0.3)


def small_tasks(n, split="test", seed=0, max_steps=6):
    dist = TaskDistribution.default()
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        t = dist.sample(rng, split)
        if t.min_steps <= max_steps:
            out.append(t)
    return out


def game_branches(game, action):
    """{next key: (probability, reward)} from the Game's own what-if API."""
    out = {}
    for prob, decision in game.branches(action):
        child = game.fork()
        reward, _ = child.resolve(action, decision)
        p, r = out.get(child.key(), (0.0, reward))
        assert r == pytest.approx(reward)
        out[child.key()] = (p + prob, reward)
    return out


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rules_are_the_games_transitions(seed):
    rng = np.random.default_rng(seed)
    for spec in small_tasks(6, "train", seed, max_steps=9):
        rngs = make_rngs(seed)
        game = Game(spec, spec.h1, rngs.humans.random(spec.horizon))
        rules = Rules(spec, spec.h1, game.order)
        while not game.over:
            state = game.key()
            for action in rules.actions(state) + [WAIT]:
                expected = game_branches(game, action)
                got = {nxt: (p, r) for p, r, nxt in rules.transitions(state, action)}
                assert set(got) == set(expected)
                for k in got:
                    assert got[k][0] == pytest.approx(expected[k][0]) and got[k][1] == pytest.approx(expected[k][1])
            legal = np.flatnonzero(game.legal_mask())
            game.step(int(rng.choice(legal)))


def test_exact_value_matches_a_monte_carlo_run_of_its_policy():
    spec = small_tasks(1, "test", seed=3)[0]
    value = expected_optimal_return(spec)
    rngs = make_rngs(11)
    oracle = ExactOraclePolicy()
    returns = np.array([play(spec, oracle, rngs.humans, rngs.layout) for _ in range(400)])
    assert abs(returns.mean() - value) < 3.5 * returns.std() / np.sqrt(len(returns)) + 1e-9


def test_exact_oracle_equals_the_theoretical_max_without_mistakes():
    from hhrc_suite.tasks import theoretical_max

    spec = TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json").with_h1(H1Profile(0.0, 0.0))
    assert expected_optimal_return(spec) == pytest.approx(theoretical_max(spec))


def test_exact_oracle_beats_the_greedy_one_where_a_refused_block_resets_the_last_color():
    # drop_repeat high: handing over a block h2 refuses makes the next handover a switch (NOTES.md)
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json")
    spec = spec.with_h1(H1Profile(0.6, 0.01))
    exact = expected_optimal_return(spec)
    greedy = mean_return(spec, OraclePolicy(), 300, seed=0)
    assert exact > greedy + 0.5


def test_planner_waits_only_when_fatigue_makes_it_pay():
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json")
    tired = spec.with_h1(H1Profile(0.05, 0.05, hesitate=0.2, fatigue=1.5))
    fresh = spec.with_h1(H1Profile(0.05, 0.05, hesitate=0.2, fatigue=-1.0))
    assert Rules(fresh, fresh.h1).waiting_matters is False
    rules = Rules(tired, tired.h1)
    planner = ExactPlanner(rules)
    state = rules.start()
    waits = 0
    for _ in range(6):  # follow the most likely branch
        action = planner.best_actions(state)[0]
        waits += action == WAIT
        state = max(rules.transitions(state, action), key=lambda b: b[0])[2]
    assert waits >= 1


def test_order_prior_is_h2s_coin():
    spec = small_tasks(1)[0]
    prior = order_prior(spec)
    assert sum(w for w, _ in prior) == pytest.approx(1.0)
    assert prior[0] == (spec.h2.loyalty, spec.order)


def check_nothing_beats(tasks, episodes):
    # paired with the exact oracle's own episodes (same humans' numbers): see test_oracle_optimality.py
    from hhrc_suite.tasks.planner import beats_oracle, oracle_returns

    policies = {"random": RandomPolicy(), "greedy-oracle": OraclePolicy(), **context_free_policies()}
    for i, spec in enumerate(tasks):
        paired = oracle_returns(spec, episodes, 500 + i)
        for name, policy in policies.items():
            rngs = make_rngs(500 + i)
            r = np.array([play(spec, policy, rngs.humans, rngs.layout) for _ in range(episodes)])
            assert not beats_oracle(r, paired)[1], (i, name)


def test_nothing_beats_the_exact_oracle_on_a_few_tasks():
    check_nothing_beats(small_tasks(4, seed=7), episodes=30)


@pytest.mark.slow
def test_nothing_beats_the_exact_oracle_on_100_tasks():
    check_nothing_beats(small_tasks(100, seed=8, max_steps=9), episodes=40)


def test_table_planner_equals_the_memoised_expectimax():
    from hhrc_suite.tasks.planner import TablePlanner

    for spec in small_tasks(3, "test", seed=4, max_steps=8):
        rules = Rules(spec, spec.h1, spec.h2.alt_order)
        exact, table = ExactPlanner(rules), TablePlanner(rules)
        assert table.value(rules.start()) == pytest.approx(exact.value(rules.start()), abs=1e-9)
        for state, v in list(exact.memo.items())[::7]:
            assert table.value(state) == pytest.approx(v, abs=1e-9)
