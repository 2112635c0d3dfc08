"""Baseline policies: the oracle is exact where it can be, heuristics see only the observation."""

import numpy as np
import pytest

from hhrc_suite.tasks import H1Profile, HeuristicPolicy, OraclePolicy, RandomPolicy, TaskDistribution, theoretical_max
from hhrc_suite.tasks.episode import mean_return, play


@pytest.fixture(scope="module")
def tasks():
    return TaskDistribution.default().sample_many(np.random.default_rng(11), 30)


def test_oracle_reaches_the_theoretical_max_when_h1_never_errs(tasks):
    for spec in tasks[:10]:
        perfect = spec.with_h1(H1Profile(0.0, 0.0)).with_h2(None)
        ret = play(perfect, OraclePolicy(), np.random.default_rng(0), np.random.default_rng(1))
        assert ret == pytest.approx(theoretical_max(perfect))


def test_ranking_random_heuristic_oracle(tasks):
    means = {}
    for name, policy in (("random", RandomPolicy()), ("heuristic", HeuristicPolicy("switch")), ("oracle", OraclePolicy())):
        means[name] = np.mean([mean_return(t, policy, 5, seed=i) for i, t in enumerate(tasks)])
    assert means["random"] < means["heuristic"] < means["oracle"] <= np.mean([theoretical_max(t) for t in tasks])


def test_oracle_prefers_the_color_h1_handles_well():
    # left takes blue or green; after a blue, an h1 that fumbles switches should get blue again
    from hhrc_suite.tasks import COLOR_NAMES, Game, TaskSpec
    from hhrc_suite.tasks.observation import encode

    spec = TaskSpec.from_file("hhrc_suite/tasks/library/two-towers.json")
    for profile, expected in ((H1Profile(0.01, 0.6), "blue"), (H1Profile(0.6, 0.01), "green")):
        game = Game(spec.with_h1(profile), profile, np.full(40, 0.99))
        for color in ("red", "red", "blue"):
            game.step(COLOR_NAMES.index(color))
        action = OraclePolicy().act(encode(game), game.legal_mask(), np.random.default_rng(0), game=game)
        assert COLOR_NAMES[action] == expected


def test_heuristic_needs_no_game_and_oracle_does():
    from hhrc_suite.tasks.observation import OBS_DIM

    obs, mask = np.zeros(OBS_DIM, np.float32), np.ones(8, bool)
    HeuristicPolicy().act(obs, mask, np.random.default_rng(0))
    with pytest.raises(ValueError, match="game"):
        OraclePolicy().act(obs, mask, np.random.default_rng(0))
    with pytest.raises(ValueError, match="prefer"):
        HeuristicPolicy("sometimes")


def test_interquartile_mean_ignores_the_tails():
    from hhrc_suite.tasks.scoring import interquartile_mean, normalized_scores

    assert interquartile_mean([0, 1, 1, 1, 1, 1, 1, 100]) == 1.0
    assert interquartile_mean([np.nan, 2.0]) == 2.0
    s = normalized_scores([5.0, 0.0, 3.0], [0.0, 0.0, 0.0], [10.0, 0.1, 3.0])
    assert s[0] == 0.5 and np.isnan(s[1]) and s[2] == 1.0
