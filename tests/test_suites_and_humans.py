"""New humans in the spec and the bodies: JSON fields, legacy mapping, suites, 5 sub-goals, parity."""

import json

import numpy as np
import pytest

from hhrc_suite.environments.batched import BatchedBuildEnv
from hhrc_suite.environments.symbolic import BuildSymbolicEnv
from hhrc_suite.tasks import H1Profile, TaskDistribution, TaskSpec, TaskSpecError
from hhrc_suite.tasks.game import DROPPED, MISPASSED, WAIT, Game
from hhrc_suite.tasks.suites import available_suites, load_suite, suite_distribution

LIB = "hhrc_suite/tasks/library/"
TWO = json.loads(open(LIB + "two-towers.json").read())


def test_legacy_h1_reads_with_the_new_mistakes_off():
    spec = TaskSpec.from_dict({**TWO, "h1": {"drop_repeat": 0.1, "drop_switch": 0.3}})
    assert spec.h1 == H1Profile(0.1, 0.3, hesitate=0.0, mispass=0.0, fatigue=0.0, confusion=0.0)
    assert spec.is_legacy and spec.to_dict()["h1"] == {"drop_repeat": 0.1, "drop_switch": 0.3}


def test_new_fields_round_trip_and_bad_values_name_the_field():
    data = json.loads(open(LIB + "five-part-house.json").read())
    spec = TaskSpec.from_dict(data)
    assert not spec.is_legacy and TaskSpec.from_json(spec.to_json()) == spec and spec.h2 == TaskSpec.from_json(spec.to_json()).h2
    bad = [({"h1": {**data["h1"], "fatigue": 7}}, "h1.fatigue"), ({"h1": {**data["h1"], "hesitate": 1.2}}, "h1.hesitate"),
           ({"h1": {**data["h1"], "mispass": "x"}}, "h1.mispass"), ({"h1": {**data["h1"], "sleepy": 1}}, "h1.sleepy"),
           ({"h2": {**data["h2"], "loyalty": 0}}, "h2.loyalty"), ({"h2": {**data["h2"], "disliked": ["pink"]}}, "h2.disliked"),
           ({"h2": {**data["h2"], "alt_order": ["floor"]}}, "h2.alt_order"), ({"h2": {"loyalty": 0.5}}, "h2.alt_order")]
    for change, field in bad:
        with pytest.raises(TaskSpecError, match=field.replace(".", r"\.")):
            TaskSpec.from_dict({**data, **change})


def test_every_library_task_plays_in_both_bodies_step_for_step():
    names = ["two-towers", "five-part-house", "picky-builder", "tired-helper", "confused-helper"]
    tasks = [TaskSpec.from_file(LIB + n + ".json") for n in names]
    tasks[0] = tasks[0].with_h1(H1Profile(0.1, 0.3))
    assert len(tasks[1].subgoals) == 5
    rng = np.random.default_rng(0)
    seeds = [3, 4, 5, 6, 7]
    batch = BatchedBuildEnv(tasks, seeds=seeds)
    singles = [BuildSymbolicEnv(task=t, max_subgoals=batch.layout.MAX_SUBGOALS) for t in tasks]
    seen = set()
    for episode in range(3):
        obs, mask = batch.reset()
        single = [env.reset(seed=s)[0] if episode == 0 else env.reset()[0] for env, s in zip(singles, seeds)]
        assert np.array_equal(np.stack(single), obs)
        ended = np.zeros(len(tasks), dtype=bool)
        while not ended.all():
            actions = np.array([rng.choice(np.flatnonzero(m)) for m in mask])
            obs, reward, term, trunc, mask = batch.step(actions)
            assert np.array_equal(obs, batch.observe())
            for b, env in enumerate(singles):
                if ended[b]:
                    continue
                o, r, t1, t2, info = env.step(int(actions[b]))
                assert np.array_equal(o, obs[b]) and np.float32(r) == reward[b] and (t1, t2) == (term[b], trunc[b])
                seen.add(info["event"].outcome if not info["event"].hesitated else "hesitated")
            ended |= term | trunc
    assert {DROPPED, MISPASSED, "hesitated"} <= seen  # the new mistakes happened and agreed
    with pytest.raises(ValueError, match="max_subgoals"):
        BuildSymbolicEnv(task=tasks[1], max_subgoals=4).reset(seed=0)


def test_wait_rests_h1_and_costs_a_step():
    spec = TaskSpec.from_file(LIB + "tired-helper.json")
    game = Game(spec, spec.h1, np.full(spec.horizon, 0.99))
    for _ in range(3):
        game.step(0)
    assert game.fatigue == 3
    reward, event = game.step(WAIT)
    assert game.fatigue == 0 and event.outcome == 0 and reward == -(game.t - game.k_start) / (game.position + 1)


def test_h2_follows_its_other_order_about_one_episode_in_three():
    spec = TaskSpec.from_file(LIB + "picky-builder.json")
    rng = np.random.default_rng(0)
    orders = [Game(spec, spec.h1, rng.random(spec.horizon)).order for _ in range(2000)]
    share = np.mean([o == spec.order_indices for o in orders])
    assert abs(share - spec.h2.loyalty) < 0.04


def test_suite_hhrc_v1_is_shipped_and_frozen():
    assert "hhrc-v1" in available_suites()
    suite = load_suite("hhrc-v1")
    assert {k: len(v) for k, v in suite.items()} == {"train": 150, "validation": 40, "test": 200}
    dist = suite_distribution("hhrc-v1")
    assert dist == TaskDistribution.named("hhrc-v1") == TaskDistribution()  # drawn before hhrc-v2 was the default
    for split, tasks in suite.items():
        assert all(dist.region(t.h1).split("-")[0] == split and t.h2 is not None for t in tasks)
    assert TaskDistribution.suite("hhrc-v1", "heldout") == suite["test"]
    assert any(t.meta["region"] == "test-extrapolation" for t in suite["test"])
    with pytest.raises(KeyError, match="available"):
        load_suite("hhrc-v0")


def test_suite_hhrc_v2_is_the_default_and_names_its_distribution():
    """hhrc-v2 is drawn from the default distribution, which its file names (the references' prior)."""
    from hhrc_suite.training.experiment import ExperimentConfig, experiment_distribution

    suite = load_suite("hhrc-v2")
    assert {k: len(v) for k, v in suite.items()} == {"train": 150, "validation": 40, "test": 200}
    dist = suite_distribution("hhrc-v2")
    assert dist == TaskDistribution.default() == TaskDistribution.named("hhrc-v2") != TaskDistribution()
    assert ExperimentConfig().suite == "hhrc-v2" and experiment_distribution(ExperimentConfig()) == dist
    assert experiment_distribution(ExperimentConfig(suite="hhrc-v1")) == TaskDistribution()
    for split, tasks in suite.items():
        assert all(dist.region(t.h1).split("-")[0] == split for t in tasks)
    # fresh draws with the file's seed give the file's tasks: the file is what the sampler wrote
    assert dist.sample_many(np.random.default_rng(0), 150, "train") == suite["train"]
