"""The exact-oracle cache: shipped values equal the planner's, a stale cache is ignored, names don't matter."""

import json

import numpy as np
import pytest

from hhrc_suite.tasks import TaskDistribution, expected_optimal_return
from hhrc_suite.tasks.oracle_values import (
    exact_oracle_values,
    load_cache,
    rules_fingerprint,
    task_key,
    write_cache,
)
from hhrc_suite.training.experiment import ConfigError, ExperimentConfig, sample_tasks


def test_shipped_cache_matches_the_planner_and_covers_the_default_run():
    cache = load_cache()
    tasks = sample_tasks(ExperimentConfig())
    needed = tasks["validation"] + tasks["heldout"] + tasks["train"][:ExperimentConfig().n_eval_train_tasks]
    missing = [t.name for t in needed if task_key(t) not in cache]
    assert not missing, f"rerun `python -m hhrc_suite.tasks.oracle_values`: {len(missing)} tasks not cached"
    for spec in tasks["validation"][:2]:
        assert cache[task_key(spec)] == pytest.approx(expected_optimal_return(spec), abs=1e-9)


def test_a_stale_cache_is_ignored_and_a_fresh_one_is_used(tmp_path):
    spec = TaskDistribution.default().sample(np.random.default_rng(5), "train")
    path = tmp_path / "values.json"
    path.write_text(json.dumps({"rules_fingerprint": "not-these-rules", "values": {task_key(spec): 1.0}}))
    assert load_cache(path) == {}
    write_cache([spec], path)
    assert json.loads(path.read_text())["rules_fingerprint"] == rules_fingerprint()
    value = load_cache(path)[task_key(spec)]
    assert value == pytest.approx(expected_optimal_return(spec))
    assert exact_oracle_values([spec], {task_key(spec): -3.5}) == [-3.5]  # a given cache is what is used


def test_task_key_ignores_the_name_but_not_the_humans():
    dist = TaskDistribution.default()
    a = dist.sample(np.random.default_rng(1), "train")
    renamed = type(a).from_dict({**a.to_dict(), "name": "another-name"})
    assert task_key(renamed) == task_key(a)
    other = type(a).from_dict({**a.to_dict(), "horizon": a.horizon + 1})
    assert task_key(other) != task_key(a)


def test_suite_config_errors_name_the_field():
    with pytest.raises(ConfigError, match="config.suite"):
        ExperimentConfig(suite="no-such-suite").validate()
    with pytest.raises(ConfigError, match="n_heldout_tasks"):
        ExperimentConfig(n_heldout_tasks=10_000).validate()
    sampled = ExperimentConfig(suite="", n_train_tasks=3, n_eval_train_tasks=3, n_heldout_tasks=2, n_validation_tasks=2)
    assert [len(v) for v in sample_tasks(sampled).values()] == [3, 2, 2]
