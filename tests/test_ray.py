"""Ray: parallel meta-test equals serial, a seed x config sweep with a killed worker, rerun skips finished.

Runs on a local Ray instance (ray.init(num_cpus=2)), no cluster. Skipped with a
message when the extra is not installed (`pip install -e '.[test]'` installs ray).
"""

import json
import os

import numpy as np
import pytest

ray = pytest.importorskip("ray", reason="ray is not installed (pip install -e '.[test]'): Ray tests skipped")
pytest.importorskip("rliable", reason="rliable is not installed (pip install -e '.[test]'): Ray tests skipped")

from hhrc_suite.tasks import TaskDistribution  # noqa: E402
from hhrc_suite.training import cli, ray_support  # noqa: E402
from hhrc_suite.training.config import PearlConfig  # noqa: E402
from hhrc_suite.training.experiment import quick_config  # noqa: E402
from hhrc_suite.training.pearl import PearlTrainer  # noqa: E402
from hhrc_suite.training.ray_eval import per_task_meta_test  # noqa: E402
from hhrc_suite.training.scores import EVAL_SEED  # noqa: E402
from hhrc_suite.training.sweep import SweepSpec, main as sweep_main, parse_grid, run_sweep  # noqa: E402

# the tiniest run that still has a PEARL evaluation row, baselines and a final meta-test
TINY = ["n_train_tasks=2", "n_heldout_tasks=3", "n_eval_train_tasks=2", "iterations=1", "eval_every=1",
        "sac_iterations=1", "baseline_episodes=1", "eval_rollouts=1", "pearl.num_grad_steps_per_iteration=2",
        "pearl.num_tasks_per_collect=2", "pearl.meta_batch_size=2"]


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    """One local Ray for the module; its workers inherit the fault-injection folder."""
    faults = tmp_path_factory.mktemp("faults")
    if ray.is_initialized():
        ray.shutdown()
    os.environ[ray_support.FAULT_DIR_ENV] = str(faults)
    try:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    finally:  # only Ray's processes (started by ray.init) see it: a fault never fires in pytest itself
        os.environ.pop(ray_support.FAULT_DIR_ENV, None)
    yield faults
    ray.shutdown()


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A tiny PEARL checkpoint (one training iteration) and four held-out tasks."""
    tasks = TaskDistribution.default().sample_many(np.random.default_rng(3), 4, "heldout")
    cfg = PearlConfig(seed=0, architecture="mlp", hidden_sizes=(32,), encoder_hidden_sizes=(32,), latent_dim=3,
                      num_grad_steps_per_iteration=2, meta_batch_size=2, batch_size=16, context_batch_size=8,
                      num_tasks_per_collect=2)
    trainer = PearlTrainer(cfg, tasks)
    trainer.train_iteration()
    path = tmp_path_factory.mktemp("ckpt") / "pearl.pt"
    trainer.save_checkpoint(path)
    return path, tasks


def test_parallel_meta_test_equals_serial_even_with_a_worker_killed(local_ray, checkpoint):
    path, tasks = checkpoint
    settings = {"eval_temperature": 1.0}  # sampled actions: a shared stream would make the two differ
    serial = per_task_meta_test(path, tasks, settings=settings, seed=7, workers=1)
    (local_ray / "eval_task").touch()  # the first actor to start a task kills itself (SIGKILL)
    parallel = per_task_meta_test(path, tasks, settings=settings, seed=7, workers=2)
    assert not (local_ray / "eval_task").exists()
    assert serial["executor"] == "serial" and parallel["executor"] == "ray" and parallel["workers"] == 2
    assert serial["returns"].shape == (4, 4)
    np.testing.assert_array_equal(parallel["returns"], serial["returns"])
    assert len(parallel["retries"]) == 1 and parallel["retries"][0]["worker_died"]
    other = per_task_meta_test(path, tasks, settings=settings, seed=8, workers=1)
    assert not np.array_equal(other["returns"], serial["returns"])  # the seed does drive the draws


def test_hhrc_eval_workers_gives_the_per_task_returns(checkpoint, tmp_path):
    """The command line's plumbing (Ray itself is tested above, through the same function)."""
    path, _ = checkpoint
    out = tmp_path / "eval.json"
    assert cli.eval_main([str(path), "--n-tasks", "2", "--workers", "1", "--temperature", "1", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert result["executor"] == "serial" and result["workers"] == 1 and result["random_streams"] == "per task"
    tasks = TaskDistribution.default().sample_many(np.random.default_rng(0), 2, "heldout")  # a bare checkpoint's
    serial = per_task_meta_test(path, tasks, settings={"eval_temperature": 1.0}, seed=EVAL_SEED, workers=1)
    assert result["per_task_final_return"] == serial["returns"][:, -1].tolist()
    assert cli.eval_main([str(path), "--workers", "0"]) == 2


def test_without_ray_the_same_evaluation_runs_serially_and_says_so(monkeypatch, checkpoint, capsys):
    path, tasks = checkpoint
    monkeypatch.setattr(ray_support, "ray_module", lambda: None)
    result = per_task_meta_test(path, tasks[:2], seed=1, workers=2)
    assert result["executor"] == "serial"
    assert "ray is not installed" in capsys.readouterr().err
    np.testing.assert_array_equal(result["returns"], per_task_meta_test(path, tasks[:2], seed=1)["returns"])


def test_without_ray_a_sweep_runs_serially_and_says_so(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(ray_support, "ray_module", lambda: None)
    spec = SweepSpec(seeds=[4], base=quick_config().with_overrides(TINY).to_dict())
    summary = run_sweep(spec, tmp_path / "serial", bootstrap_reps=50)
    assert "ray is not installed" in capsys.readouterr().err
    assert summary["executor"] == "serial" and summary["n_finished"] == 1
    assert summary["trials"]["base/seed4"]["attempts"] == 1
    assert (tmp_path / "serial" / "base" / "seed4" / "summary.json").exists()


def test_grid_parsing_and_bad_values_fail_before_any_work(tmp_path):
    assert parse_grid(["pearl.kl_lambda=0.1,1.0", "pearl.hidden_sizes=[[32],[32,32]]"]) == [
        ("pearl.kl_lambda", [0.1, 1.0]), ("pearl.hidden_sizes", [[32], [32, 32]])]
    with pytest.raises(ValueError, match="distinct"):
        parse_grid(["seed=1,1"])
    assert sweep_main(["--out", str(tmp_path / "s"), "--quick", "--sweep", "pearl.no_such_field=1,2"]) == 2
    assert not (tmp_path / "s" / "base").exists()


def test_sweep_survives_a_killed_worker_aggregates_and_rerun_skips(local_ray, tmp_path):
    spec = SweepSpec(seeds=[0, 1, 2], grid=parse_grid(["pearl.kl_lambda=0.1,1.0"]),
                     base=quick_config().with_overrides(TINY).to_dict())
    (local_ray / "trial_running").touch()  # the first worker to see its run under way is SIGKILLed
    summary = run_sweep(spec, tmp_path / "sweep", max_retries=2, bootstrap_reps=200)
    assert not (local_ray / "trial_running").exists()
    assert summary["executor"] == "ray" and summary["n_finished"] == 6 and summary["n_failed"] == 0
    assert len(summary["retried_trials"]) == 1
    retried = summary["trials"][summary["retried_trials"][0]]
    assert retried["attempts"] == 2 and retried["status"] == "finished"
    assert retried["lost_attempts"][0]["retried"] and "Error" in retried["lost_attempts"][0]["error"]
    for name in ("pearl.kl_lambda=0.1", "pearl.kl_lambda=1.0"):
        agg = summary["aggregate"]["configs"][name]
        assert agg["n_seeds"] == 3 and agg["seeds"] == [0, 1, 2]
        iqm = agg["heldout_score_iqm"]
        assert iqm["ci95"][0] <= iqm["value"] <= iqm["ci95"][1]
        for seed in (0, 1, 2):  # each trial is an hhrc-train run folder
            run = tmp_path / "sweep" / name / f"seed{seed}"
            assert json.loads((run / "config.json").read_text())["seed"] == seed
            assert (run / "summary.json").exists() and (run / "pearl.pt").exists()
    assert (tmp_path / "sweep" / "fig3.png").stat().st_size > 0
    assert (tmp_path / "sweep" / "aggregate.png").stat().st_size > 0
    on_disk = json.loads((tmp_path / "sweep" / "summary.json").read_text())
    assert on_disk["retried_trials"] == summary["retried_trials"]

    # started again: nothing is rerun, the earlier retry is still on record
    mtimes = {p: p.stat().st_mtime_ns for p in (tmp_path / "sweep").glob("*/seed*/summary.json")}
    again = run_sweep(spec, tmp_path / "sweep", bootstrap_reps=200)
    assert {r["status"] for r in again["trials"].values()} == {"skipped (finished before)"}
    assert again["retried_trials"] == summary["retried_trials"]
    assert {p: p.stat().st_mtime_ns for p in mtimes} == mtimes
    assert json.dumps(again["aggregate"], sort_keys=True) == json.dumps(summary["aggregate"], sort_keys=True)


@pytest.mark.slow
def test_physics_meta_test_over_two_workers_equals_serial(local_ray, checkpoint):
    """The MuJoCo body: each actor holds its own scene, re-tasked; same returns, failures and steps."""
    path, tasks = checkpoint
    serial = per_task_meta_test(path, tasks[:2], backend="physics", seed=3, workers=1)
    parallel = per_task_meta_test(path, tasks[:2], backend="physics", seed=3, workers=2)
    np.testing.assert_array_equal(parallel["returns"], serial["returns"])
    assert parallel["physical_failures"] == serial["physical_failures"]
    assert parallel["high_level_steps"] == serial["high_level_steps"] > 0
