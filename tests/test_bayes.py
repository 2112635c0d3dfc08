"""The Bayes-adaptive reference learns the hidden part across episodes; the half-oracles hold the truth."""

import numpy as np

from hhrc_suite.tasks import TaskDistribution, TaskSpec
from hhrc_suite.tasks.bayes import BeliefPolicy, play_with_belief, state_before
from hhrc_suite.tasks.rng import make_rngs


def test_order_memory_concentrates_on_h2s_two_orders():
    dist = TaskDistribution.default()
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/five-part-house.json")
    ba = BeliefPolicy(dist, "test", seed=0)
    ba.set_task(spec)
    rngs = make_rngs(1)
    idx = {o: i for i, o in enumerate(ba.orders)}
    pair = [idx[spec.order_indices], idx[tuple(spec.subgoal_index[n] for n in spec.h2.alt_order)]]
    first = ba._order_prior()[pair].sum()
    for _ in range(5):
        play_with_belief(spec, ba, rngs.humans, rngs.layout)
    assert first < 0.05 and ba._order_prior()[pair].sum() > 0.8  # 120 orders a priori, two after five episodes
    ba.set_task(spec)  # a new task forgets
    assert ba._order_prior()[pair].sum() == first


def test_a_new_task_forgets_the_disliked_color_too():
    # the dislike posterior once outlived set_task: a run's first episode knew the last run's disliked color
    dist = TaskDistribution.default()
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/picky-builder.json")
    ba = BeliefPolicy(dist, "test", seed=0)
    ba.set_task(spec)
    prior = ba._dislike_marginal().copy()
    rngs = make_rngs(5)
    for _ in range(3):
        play_with_belief(spec, ba, rngs.humans, rngs.layout)
    assert not np.allclose(ba._dislike_marginal(), prior)
    ba.set_task(spec)
    assert np.array_equal(ba._dislike_marginal(), prior)
    again, fresh = make_rngs(6), make_rngs(6)  # the same run as a fresh policy's, episode for episode
    other = BeliefPolicy(dist, "test", seed=0)
    other.set_task(spec)
    assert [play_with_belief(spec, ba, again.humans, again.layout) for _ in range(2)] == \
        [play_with_belief(spec, other, fresh.humans, fresh.layout) for _ in range(2)]


def test_h1_particles_move_towards_the_truth():
    dist = TaskDistribution.default()
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/tired-helper.json")  # fatigue 1.3, far above the prior
    ba = BeliefPolicy(dist, "test", seed=0)
    ba.set_task(spec)
    fatigue = np.array([p.fatigue for p in ba.profiles])
    prior_mean = fatigue.mean()
    rngs = make_rngs(2)
    for _ in range(4):
        play_with_belief(spec, ba, rngs.humans, rngs.layout)
    assert abs(ba.h1_weights() @ fatigue - spec.h1.fatigue) < abs(prior_mean - spec.h1.fatigue)


def test_half_oracles_hold_the_part_they_are_told():
    dist = TaskDistribution.default()
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/picky-builder.json")
    h1 = BeliefPolicy(dist, "test", told=("h1",), carry=False)
    h1.set_task(spec)
    assert h1.profiles == [spec.h1] and h1.name == "half-oracle-h1"
    h2 = BeliefPolicy(dist, "test", told=("h2",), carry=False)
    h2.set_task(spec)
    rngs = make_rngs(3)
    play_with_belief(spec, h2, rngs.humans, rngs.layout)
    assert len(h2.h2_orders) == 1 and h2.pickiness == spec.h2.pickiness


def test_told_everything_the_planning_rule_plays_as_the_exact_oracle():
    from hhrc_suite.tasks.planner import oracle_returns

    dist = TaskDistribution.default()
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/confused-helper.json")
    both = BeliefPolicy(dist, "test", told=("h1", "h2"), carry=False, rule="plan")
    rngs = make_rngs(4)
    both.set_task(spec)
    r = np.array([play_with_belief(spec, both, rngs.humans, rngs.layout) for _ in range(30)])
    d = r - oracle_returns(spec, 30, 4)
    assert abs(d.mean()) <= 2 * d.std(ddof=1) / np.sqrt(len(d)) + 1e-9


def test_the_rule_is_named_and_checked():
    import pytest

    dist = TaskDistribution.default()
    from hhrc_suite.tasks.bayes import RULE

    other = "plan" if RULE == "greedy" else "greedy"
    assert BeliefPolicy(dist).name == "bayes-adaptive" and BeliefPolicy(dist, rule=RULE).name == "bayes-adaptive"
    assert BeliefPolicy(dist, told=("h2",), rule=other).name == f"half-oracle-h2-{other}"
    with pytest.raises(ValueError, match="rule"):
        BeliefPolicy(dist, rule="qmdp?")


def test_the_wait_rule_still_waits_for_a_fast_tiring_h1_and_lookahead_1_never_does():
    from hhrc_suite.tasks.bayes import WAIT_LOOKAHEAD
    from hhrc_suite.tasks.game import WAIT

    dist = TaskDistribution.default()
    spec = TaskSpec.from_file("hhrc_suite/tasks/library/tired-helper.json")  # fatigue 1.3: waiting pays
    waits = {}
    for n in (1, WAIT_LOOKAHEAD):
        ba = BeliefPolicy(dist, "test", told=("h1",), carry=False, wait_lookahead=n)
        ba.set_task(spec)
        rngs = make_rngs(7)
        acts = []
        for _ in range(3):
            game, _ = _play_logged(spec, ba, rngs)
            acts += [e.color for e in game.events]
        waits[n] = acts.count(WAIT)
    assert waits[1] == 0 and waits[WAIT_LOOKAHEAD] > 0


def _play_logged(spec, policy, rngs):
    from hhrc_suite.tasks.episode import new_game

    game = new_game(spec, rngs.humans)
    policy.reset()
    total = 0.0
    while not game.over:
        before = state_before(game)
        action = policy.act(None, game.legal_mask(), rngs.layout, game=game)
        reward, event = game.step(action)
        policy.observe(before, action, event)
        total += reward
    policy.end_episode()
    return game, total
