"""The experiment runner end to end: run folder, summary contract, resume, Ctrl-C, hhrc-eval."""

import json
import os
import signal
import threading

import numpy as np
import pytest
import torch

from hhrc_suite.training import cli
from hhrc_suite.training.config import PearlConfig
from hhrc_suite.training.experiment import ExperimentConfig, quick_config
from hhrc_suite.training.loop import Interrupted, run_experiment
from hhrc_suite.training.pearl import PearlTrainer

SUMMARY_CONTRACT = ("heldout_return", "train_return", "theoretical_max", "oracle_return", "non_adaptive_return",
                    "random_return", "heldout_normalized_score")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("run") / "quick"
    summary = run_experiment(quick_config(seed=0), run, progress=False)
    return run, summary


def test_run_folder_holds_everything(quick_run):
    run, summary = quick_run
    for name in ("config.json", "tasks.json", "baselines.json", "pearl.pt", "sac.pt", "metrics.csv",
                 "summary.json", "fig3.png", "adaptation.png", "state.json"):
        assert (run / name).exists(), name
    assert any((run / "tb").iterdir())
    on_disk = json.loads((run / "summary.json").read_text())
    for key in SUMMARY_CONTRACT:
        assert isinstance(on_disk[key], float) and np.isfinite(on_disk[key]), key
    assert on_disk["theoretical_max"] >= on_disk["oracle_return"] > on_disk["random_return"]
    assert len(on_disk["adaptation"]["heldout_return"]) == 4
    # the config it ran reads back into the same config
    assert ExperimentConfig.from_dict(json.loads((run / "config.json").read_text())) == quick_config(seed=0)
    # checkpoints load with weights_only=True
    torch.load(run / "pearl.pt", weights_only=True)


def test_existing_run_is_not_overwritten(quick_run):
    run, _ = quick_run
    with pytest.raises(FileExistsError, match="--resume"):
        run_experiment(quick_config(), run, progress=False)


def test_ctrl_c_saves_a_checkpoint_and_resume_finishes(tmp_path, monkeypatch):
    cfg = quick_config(seed=1)
    cfg.iterations, cfg.sac_iterations, cfg.parallel_baseline = 4, 1, False
    real = PearlTrainer.train_iteration
    calls = {"n": 0}

    def interrupt_at_third(self, stop=None):
        calls["n"] += 1
        if calls["n"] == 3:  # 1 SAC iteration, 1 PEARL iteration, then Ctrl-C during the next one
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, stop)

    monkeypatch.setattr(PearlTrainer, "train_iteration", interrupt_at_third)
    run = tmp_path / "r"
    with pytest.raises(Interrupted, match="--resume"):
        run_experiment(cfg, run, progress=False)
    state = json.loads((run / "state.json").read_text())
    # the interrupted iteration ran to its end and was checkpointed there
    assert state["sac_iteration"] == 1 and state["pearl_iteration"] == 2
    assert PearlTrainer.read_checkpoint(run / "pearl.pt")["iteration"] == 2
    monkeypatch.setattr(PearlTrainer, "train_iteration", real)
    summary = run_experiment(None, run, resume=True, progress=False)
    assert summary["pearl_iterations"] == 4 and summary["sac_iterations"] == 1
    assert summary["resumed_from"] == [{"phase": "training", "sac_iteration": 1, "pearl_iteration": 2}]


def test_ctrl_c_with_the_baseline_in_a_thread_saves_both_phases(tmp_path, monkeypatch):
    cfg = quick_config(seed=3)
    cfg.iterations, cfg.sac_iterations = 4, 6
    assert cfg.parallel_baseline
    real = PearlTrainer.train_iteration
    pearl_calls = {"n": 0}

    def interrupt_pearl_at_second(self, stop=None):
        if threading.current_thread() is threading.main_thread() and self.cfg.latent_dim > 0:
            pearl_calls["n"] += 1
            if pearl_calls["n"] == 2:
                os.kill(os.getpid(), signal.SIGTERM)
        return real(self, stop)

    monkeypatch.setattr(PearlTrainer, "train_iteration", interrupt_pearl_at_second)
    run = tmp_path / "p"
    with pytest.raises(Interrupted, match="--resume"):
        run_experiment(cfg, run, progress=False)
    state = json.loads((run / "state.json").read_text())
    assert state["pearl_iteration"] == 2
    assert PearlTrainer.read_checkpoint(run / "pearl.pt")["iteration"] == 2
    # the SAC thread stopped too, with a checkpoint that matches the state it left
    assert PearlTrainer.read_checkpoint(run / "sac.pt")["iteration"] == state["sac_iteration"] >= 1
    monkeypatch.setattr(PearlTrainer, "train_iteration", real)
    summary = run_experiment(None, run, resume=True, progress=False)
    assert summary["pearl_iterations"] == 4 and summary["sac_iterations"] == 6


def test_a_failing_baseline_thread_stops_the_run_with_its_error(tmp_path, monkeypatch):
    cfg = quick_config(seed=4)
    cfg.iterations = 10_000  # PEARL would train for long if the failure did not stop it
    real = PearlTrainer.train_iteration

    def sac_fails(self, stop=None):
        if self.cfg.latent_dim == 0:
            raise RuntimeError("sac broke")
        return real(self, stop)

    monkeypatch.setattr(PearlTrainer, "train_iteration", sac_fails)
    with pytest.raises(RuntimeError, match="sac broke"):
        run_experiment(cfg, tmp_path / "f", progress=False)


def test_cli_errors_are_clear(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"iterations": -1}))
    assert cli.train_main(["--config", str(bad), "--out", str(tmp_path / "x"), "--no-progress"]) == 2
    assert "config.iterations" in capsys.readouterr().err
    assert cli.train_main(["--resume", str(tmp_path / "nothing"), "--no-progress"]) == 2
    assert "state.json" in capsys.readouterr().err
    assert cli.train_main(["--set", "pearl.nonsense=1", "--out", str(tmp_path / "y")]) == 2
    assert "pearl.nonsense" in capsys.readouterr().err
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint")
    assert cli.eval_main([str(corrupt)]) == 2
    assert "corrupt" in capsys.readouterr().err


def test_eval_cli_on_the_run(quick_run, capsys):
    run, summary = quick_run
    assert cli.eval_main([str(run), "--backend", "symbolic"]) == 0
    result = json.loads((run / "eval_symbolic_heldout.json").read_text())
    assert result["n_tasks"] == summary["n_heldout_tasks"]
    assert len(result["return_curve"]) == 4
    # the same seed and checkpoint give the same meta-test as the run's own final evaluation (1 rollout)
    out = capsys.readouterr().out
    assert "return after 0,1,2,3" in out
    assert "eval_online_context=True" in out  # the protocol it meta-tested with, the structured preset's


def test_eval_cli_meta_test_settings(quick_run, tmp_path, capsys):
    run, _ = quick_run
    out = tmp_path / "e.json"
    assert cli.eval_main([str(run), "--temperature", "0", "--prior-mean", "--posterior-mean", "--online-context",
                          "--out", str(out)]) == 0
    assert json.loads(out.read_text())["meta_test"] == {"eval_online_context": True, "eval_posterior_mean": True,
                                                        "eval_prior_mean": True, "eval_temperature": 0.0}
    # without flags the checkpoint's own meta-test settings hold (here: ones that differ from the defaults)
    ckpt = torch.load(run / "pearl.pt", weights_only=True)
    ckpt["config"].update(eval_posterior_mean=True, eval_prior_mean=True, eval_temperature=0.5,
                          eval_online_context=True)
    torch.save(ckpt, tmp_path / "own.pt")
    assert cli.eval_main([str(tmp_path / "own.pt"), "--n-tasks", "2", "--out", str(out)]) == 0
    assert json.loads(out.read_text())["meta_test"] == {"eval_online_context": True, "eval_posterior_mean": True,
                                                        "eval_prior_mean": True, "eval_temperature": 0.5}
    assert cli.eval_main([str(run), "--temperature", "-1", "--out", str(out)]) == 2
    assert "pearl.eval_temperature: must be >= 0" in capsys.readouterr().err


def test_metrics_csv_has_one_schema(quick_run):
    import csv

    run, _ = quick_run
    with (run / "metrics.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {r["phase"] for r in rows} == {"sac", "pearl"}
    for r in rows:
        assert None not in r  # no row longer than the header
        float(r["heldout_score"]), float(r["validation_score"])
    trained = [r for r in rows if r["iteration"] != "0"]  # iteration 0: evaluated before any update, no losses
    assert all(r["alpha"] == r["kl"] == "" for r in rows if r["iteration"] == "0")
    assert all(float(r["alpha"]) > 0 for r in trained)
    assert all(r["kl"] == "" for r in trained if r["phase"] == "sac")
    assert all(float(r["kl"]) >= 0 for r in trained if r["phase"] == "pearl")


def test_time_budget_stops_training_and_still_summarises(tmp_path):
    cfg = quick_config(seed=2)
    cfg.iterations, cfg.sac_iterations, cfg.time_budget_s = 10_000, 10_000, 1.0
    summary = run_experiment(cfg, tmp_path / "b", progress=False)
    assert summary["stopped_by_budget"]
    assert summary["pearl_iterations"] < 100 and summary["sac_iterations"] < 100
    assert np.isfinite(summary["heldout_normalized_score"])


def test_partial_config_files_keep_the_experiment_defaults():
    cfg = ExperimentConfig.from_dict({"iterations": 5, "pearl": {"kl_lambda": 1.0}})
    default = ExperimentConfig()
    assert cfg.iterations == 5 and cfg.pearl.kl_lambda == 1.0
    assert cfg.pearl.architecture == default.pearl.architecture
    assert cfg.pearl.hidden_sizes == default.pearl.hidden_sizes
    with pytest.raises(ValueError, match="config.pearl"):
        ExperimentConfig.from_dict({"pearl": [1]})


def test_configs_from_before_eval_temperature_map_deterministic_eval():
    assert PearlConfig.from_dict({"deterministic_eval": True}).eval_temperature == 0.0
    assert PearlConfig.from_dict({"deterministic_eval": False}).eval_temperature == 1.0
    with pytest.raises(ValueError, match="eval_temperature"):
        PearlConfig(eval_temperature=-1.0)


def test_two_runs_of_one_config_give_the_same_summary(quick_run, tmp_path):
    """The fixed schedule: no wall-clock budget, so the same config and seed train the same."""
    from hhrc_suite.training.loop import WALL_CLOCK_KEYS

    run, first = quick_run
    second = run_experiment(quick_config(seed=0), tmp_path / "again", progress=False)
    drop = set(WALL_CLOCK_KEYS) | {"resumed_from"}
    assert {k: v for k, v in first.items() if k not in drop} == {k: v for k, v in second.items() if k not in drop}
    assert (run / "meta_test.json").read_text() == (tmp_path / "again" / "meta_test.json").read_text()


def test_default_schedule_is_fixed_and_evaluated_from_iteration_0(quick_run):
    cfg = ExperimentConfig()
    assert cfg.time_budget_s == 0 and cfg.iterations // cfg.eval_every + 1 >= 10
    run, summary = quick_run
    rows = [line.split(",") for line in (run / "metrics.csv").read_text().splitlines()[1:]]
    for phase in ("pearl", "sac"):
        iterations = [int(r[1]) for r in rows if r[0] == phase]
        assert iterations[0] == 0 and iterations == sorted(iterations)
    assert set(summary) >= {"validation_return", "heldout_cumulative_return", "intervals"}
    iv = summary["intervals"]["heldout"]["cumulative"]
    assert iv["iqm_ci"][0] <= iv["iqm"] <= iv["iqm_ci"][1]


def test_paper_variant_is_flat_and_generic():
    cfg = ExperimentConfig().with_overrides(["pearl.variant=paper"])
    assert (cfg.pearl.architecture, cfg.pearl.slot_latent_dim, cfg.pearl.film) == ("mlp", 0, False)
    with pytest.raises(ValueError, match="pearl.variant=paper"):
        ExperimentConfig().with_overrides(["pearl.variant=paper", "pearl.slot_latent_dim=2"])
    with pytest.raises(ValueError, match="pearl.variant"):
        ExperimentConfig().with_overrides(["pearl.variant=fancy"])
