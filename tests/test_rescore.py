"""Rescoring a finished run folder's checkpoints with more context sequences (evaluation.rescore_run) and
headline.py's --meta-test-file reading the result."""

import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from hhrc_suite.training.config import ConfigError
from hhrc_suite.training.evaluation import meta_test_sequences, rescore_main, rescore_run
from hhrc_suite.training.experiment import load_tasks, quick_config
from hhrc_suite.training.loop import run_experiment
from hhrc_suite.training.pearl import PearlTrainer

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("rescore") / "default" / "seed0"
    run_experiment(quick_config(seed=0), run, progress=False)
    return run


def test_rescore_has_meta_test_shape_and_is_deterministic(quick_run, one_torch_thread):
    first = rescore_run(quick_run, sequences=2, out_name="meta_test_2.json")
    written = json.loads((quick_run / "meta_test_2.json").read_text())
    assert written == json.loads(json.dumps(first))
    original = json.loads((quick_run / "meta_test.json").read_text())
    assert written["context_episodes"] == original["context_episodes"] == [0, 1, 2, 3]
    for split in ("heldout", "validation"):
        if split not in original:
            continue
        assert set(written[split]) == set(original[split]) == {"pearl", "sac"}
        for learner in ("pearl", "sac"):
            assert np.shape(written[split][learner]) == np.shape(original[split][learner])
            assert np.isfinite(written[split][learner]).all()
    assert written["sequences"] == 2 and written["rollouts"] == json.loads((quick_run / "config.json").read_text())["eval_rollouts"]
    again = rescore_run(quick_run, sequences=2, out_name=None)
    assert again == first  # same checkpoints, same seed: the same numbers


def test_sequences_average_independent_sequences(quick_run, one_torch_thread):
    specs = load_tasks(quick_run / "tasks.json")["heldout"][:3]
    trainer = PearlTrainer.from_checkpoint(quick_run / "pearl.pt", specs[:1])
    two = meta_test_sequences(trainer, specs, sequences=2, rollouts=1)
    trainer = PearlTrainer.from_checkpoint(quick_run / "pearl.pt", specs[:1])
    per_copy = trainer.meta_test(list(specs) * 2, n_context_episodes=3, n_eval_rollouts=1, seed=12345)
    assert two.shape == (3, 4)
    np.testing.assert_allclose(two, (per_copy[:3] + per_copy[3:]) / 2)
    with pytest.raises(ConfigError):
        meta_test_sequences(trainer, specs, sequences=0)


def test_rescore_cli_and_headline_meta_test_file(quick_run, capsys, one_torch_thread):
    assert rescore_main([str(quick_run), "--sequences", "2", "--out", "meta_test_cli.json"]) == 0
    assert "test PEARL after 0..3" in capsys.readouterr().out
    sys.path.insert(0, str(BENCHMARKS))
    try:
        headline = importlib.import_module("headline")
    finally:
        sys.path.remove(str(BENCHMARKS))
    root = quick_run.parents[1]
    assert headline.load_runs(root, "default") == [quick_run]  # the default file: as before
    assert headline.load_runs(root, "default", "meta_test_cli.json") == [quick_run]
    assert headline.load_runs(root, "default", "no_such.json") == []
    R = headline.learner_matrix([quick_run], "heldout", "pearl", "meta_test_cli.json")
    expected = json.loads((quick_run / "meta_test_cli.json").read_text())["heldout"]["pearl"]
    np.testing.assert_array_equal(R[0], expected)
