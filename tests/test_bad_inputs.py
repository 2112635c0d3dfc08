"""Every bad input of docs/bad_inputs.md, one test each: one line on stderr naming the problem, exit 2
(130 for a signal), and no work done before the error."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from hhrc_suite.training import cli, render_cli

DOC = Path(__file__).parent.parent / "docs" / "bad_inputs.md"
TINY = ["--quick", "--seed", "5", "--set", "iterations=2", "--set", "eval_every=2", "--set", "sac_iterations=2",
        "--set", "n_train_tasks=4", "--set", "n_eval_train_tasks=3", "--set", "n_heldout_tasks=3",
        "--set", "baseline_episodes=2", "--set", "pearl.num_grad_steps_per_iteration=4", "--no-progress"]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("bad") / "run"
    assert cli.train_main([*TINY, "--out", str(run)]) == 0
    return run


def one_line_error(capsys, prog: str, *needles: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"{prog}: error: "), err
    for needle in needles:
        assert needle in err, err
    return err


def exit_code(main, argv) -> int:
    """A CLI's exit code, whether it returns it or argparse exits with it."""
    try:
        return main(argv)
    except SystemExit as e:
        return e.code


# (id in docs/bad_inputs.md, hhrc-train arguments, what the one-line error must name)
TRAIN_CASES = [
    ("kl_lambda_negative", ["--set", "pearl.kl_lambda=-1"], ["config.pearl.kl_lambda", ">= 0", "-1"]),
    ("gamma_above_one", ["--set", "pearl.gamma=1.5"], ["config.pearl.gamma", "[0.0, 1.0]", "1.5"]),
    ("grad_steps_negative", ["--set", "pearl.num_grad_steps_per_iteration=-1"],
     ["config.pearl.num_grad_steps_per_iteration", ">= 0"]),
    ("seed_not_a_number_set", ["--set", "seed=abc"], ["config.seed", "an integer", "'abc'"]),
    ("seed_not_a_number_flag", ["--seed", "abc"], ["--seed", "invalid int value"]),
    ("hidden_sizes_a_number", ["--set", "pearl.hidden_sizes=5"], ["config.pearl.hidden_sizes", "list", "5"]),
    ("hidden_sizes_empty", ["--set", "pearl.hidden_sizes=[]"], ["config.pearl.hidden_sizes", "non-empty"]),
    ("hidden_sizes_three_for_color_equivariant", ["--set", "pearl.hidden_sizes=[64,64,64]"],
     ["config.pearl.hidden_sizes", "at most 2"]),
    ("gamma_not_a_number", ["--set", "pearl.gamma=abc"], ["config.pearl.gamma", "finite number", "'abc'"]),
    ("device_gpu", ["--device", "gpu"], ["pearl.device", "'cpu', 'cuda' or 'cuda:N'", "'gpu'"]),
    ("time_budget_negative", ["--set", "time_budget_s=-5"], ["config.time_budget_s", ">= 0.0"]),
    ("eval_tasks_more_than_train_tasks", ["--set", "n_eval_train_tasks=500"],
     ["config.n_eval_train_tasks", "config.n_train_tasks"]),
    ("unknown_field", ["--set", "pearl.nonsense=1"], ["pearl.nonsense", "unknown field"]),
    ("slot_latent_without_next_obs", ["--set", "pearl.use_next_obs_in_context=false"],
     ["pearl.slot_latent_dim", "use_next_obs_in_context"]),
]


@pytest.mark.parametrize("case, argv, needles", TRAIN_CASES, ids=[c[0] for c in TRAIN_CASES])
def test_train_config_errors(case, argv, needles, tmp_path, capsys):
    out = tmp_path / "run"
    assert exit_code(cli.train_main, [*argv, "--out", str(out), "--no-progress"]) == 2
    one_line_error(capsys, "hhrc-train", *needles)
    assert not out.exists()  # refused before any work


def test_config_file_with_seed_as_a_string(tmp_path, capsys):
    config = tmp_path / "c.json"
    config.write_text(json.dumps({"seed": "3"}))
    assert cli.train_main(["--config", str(config), "--out", str(tmp_path / "r")]) == 2
    one_line_error(capsys, "hhrc-train", "config.seed", "an integer", "'3'")


def test_config_file_not_json(tmp_path, capsys):
    config = tmp_path / "c.json"
    config.write_text("{seed: 3")
    assert cli.train_main(["--config", str(config), "--out", str(tmp_path / "r")]) == 2
    one_line_error(capsys, "hhrc-train", f"--config {config}")


def test_resume_with_other_settings_refuses(finished_run, capsys):
    assert cli.train_main(["--resume", str(finished_run), "--set", "pearl.kl_lambda=1.0", "--seed", "9"]) == 2
    one_line_error(capsys, "hhrc-train", "pearl.kl_lambda", "pearl.seed", "seed", "differ")


def test_resume_of_a_finished_run_refuses_without_overwrite(finished_run, capsys):
    before = (finished_run / "summary.json").read_bytes()
    assert cli.train_main(["--resume", str(finished_run)]) == 2
    one_line_error(capsys, "hhrc-train", "finished", "--overwrite")
    assert (finished_run / "summary.json").read_bytes() == before


def test_resume_of_a_finished_run_with_a_runtime_change_and_overwrite(finished_run, capsys):
    """Runtime-only settings (device, threads, meta-test) may change: the final meta-test is redone."""
    code = cli.train_main(["--resume", str(finished_run), "--overwrite", "--set", "pearl.eval_temperature=0",
                           "--set", "pearl.torch_num_threads=1", "--no-progress"])
    assert code == 0
    summary = json.loads((finished_run / "summary.json").read_text())
    assert summary["resumed_from"][-1]["phase"] == "done"


def test_resume_of_a_folder_that_is_no_run(tmp_path, capsys):
    assert cli.train_main(["--resume", str(tmp_path)]) == 2
    one_line_error(capsys, "hhrc-train", "state.json", "not a run folder")


def test_out_onto_an_existing_run(finished_run, capsys):
    assert cli.train_main([*TINY, "--out", str(finished_run)]) == 2
    one_line_error(capsys, "hhrc-train", "already holds a run", "--resume")


def test_sigint_during_the_baselines_leaves_a_resumable_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("HHRC_FAULT", "baselines:1:INT")
    run = tmp_path / "run"
    assert cli.train_main([*TINY, "--out", str(run)]) == 130
    err = capsys.readouterr().err
    assert f"hhrc-train --resume {run}" in err and "Traceback" not in err
    assert json.loads((run / "state.json").read_text())["phase"] == "baselines"


@pytest.mark.parametrize("argv, needles", [
    (["--n-tasks", "-1"], ["n_tasks", ">= 1", "-1"]),
    (["--rollouts", "0"], ["rollouts", ">= 1"]),
    (["--temperature", "-1"], ["pearl.eval_temperature", ">= 0"]),
], ids=["eval_n_tasks_negative", "eval_rollouts_zero", "eval_temperature_negative"])
def test_eval_flag_errors(finished_run, argv, needles, capsys):
    assert cli.eval_main([str(finished_run), *argv]) == 2
    one_line_error(capsys, "hhrc-eval", *needles)


@pytest.mark.parametrize("content, needles", [
    (b"", ["empty (0 bytes)"]),
    (b"not a checkpoint", ["corrupt or not a torch file: not a zip archive (starts with b'not '"]),
], ids=["checkpoint_empty", "checkpoint_garbage"])
def test_bad_checkpoints(tmp_path, content, needles, capsys):
    ckpt = tmp_path / "pearl.pt"
    ckpt.write_bytes(content)
    assert cli.eval_main([str(ckpt)]) == 2
    err = one_line_error(capsys, "hhrc-eval", *needles)
    assert not re.search(r"torch file: *$", err)  # a reason follows
    assert render_cli.main(["--checkpoint", str(ckpt), "--out", str(tmp_path / "x.gif")]) == 2
    one_line_error(capsys, "hhrc-render", *needles)


def test_render_checkpoint_missing(tmp_path, capsys):
    assert render_cli.main(["--checkpoint", str(tmp_path / "none.pt"), "--out", str(tmp_path / "x.gif")]) == 2
    one_line_error(capsys, "hhrc-render", "none.pt")


def test_render_bad_flags(tmp_path, capsys):
    assert exit_code(render_cli.main, ["--out", str(tmp_path / "x.avi")]) == 2
    one_line_error(capsys, "hhrc-render", "--out", ".avi")


def test_every_documented_case_is_tested():
    rows = re.findall(r"^\| `([a-z0-9_]+)` \|", DOC.read_text(), flags=re.M)
    tested = {c[0] for c in TRAIN_CASES} | {
        "config_seed_string", "config_not_json", "resume_other_settings", "resume_finished", "resume_finished_overwrite",
        "resume_not_a_run", "out_existing_run", "sigint_baselines", "eval_n_tasks_negative", "eval_rollouts_zero",
        "eval_temperature_negative", "checkpoint_empty", "checkpoint_garbage", "render_checkpoint_missing",
        "render_bad_out"}
    assert rows and set(rows) == tested, set(rows) ^ tested
    assert os.path.exists(DOC)
