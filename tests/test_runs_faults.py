"""Runs that survive faults and reproduce exactly (issue 11).

Each test runs `hhrc-train` in a subprocess, kills or signals it at chosen points
(``HHRC_FAULT``, see hhrc_suite/training/faults.py), resumes it, and compares the result
with an uninterrupted run of the same command: summary.json (less the wall-clock keys and
the resume record), metrics.csv (less wall_s) and the final checkpoints must be identical.

Every run of the module imports one copy of hhrc_suite taken when the module starts (``code_snapshot``): the
runs of a test are up to minutes apart, and in a working tree that others edit meanwhile a later run could
import other code (or a half-saved file) than the earlier one it is compared with.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

import hhrc_suite
from hhrc_suite.training.loop import WALL_CLOCK_KEYS

# a run of a few seconds that still has two evaluations and checkpoints per learner
TINY = ["--quick", "--seed", "5", "--set", "iterations=4", "--set", "eval_every=2", "--set", "sac_iterations=4",
        "--set", "n_train_tasks=4", "--set", "n_eval_train_tasks=3", "--set", "n_heldout_tasks=3",
        "--set", "baseline_episodes=2", "--set", "pearl.num_grad_steps_per_iteration=8"]
INTERRUPTED = 130  # what hhrc-train returns after SIGINT/SIGTERM
KILLED = -signal.SIGKILL


SNAPSHOT: dict[str, Path] = {}  # "root": the folder holding this module's copy of hhrc_suite (code_snapshot)


@pytest.fixture(scope="module", autouse=True)
def code_snapshot(tmp_path_factory) -> Path:
    """hhrc_suite as it is now (sources and data files, no bytecode), which every run of the module imports."""
    root = tmp_path_factory.mktemp("code")
    shutil.copytree(Path(hhrc_suite.__file__).parent, root / "hhrc_suite",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    SNAPSHOT["root"] = root
    yield root
    SNAPSHOT.clear()


def python(args: list[str], fault: str | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python ARGS`` importing the module's snapshot of hhrc_suite (its folder is the cwd: first on sys.path)."""
    root = SNAPSHOT["root"]
    env = {**os.environ, "HHRC_FAULT": fault or "", "PYTHONPATH": os.pathsep.join(
        [str(root), *filter(None, [os.environ.get("PYTHONPATH")])])}
    return subprocess.run([sys.executable, *args], env=env, cwd=root, capture_output=True, text=True,
                          timeout=timeout)


def train(args: list[str], fault: str | None = None) -> subprocess.CompletedProcess:
    return python(["-m", "hhrc_suite.training.cli", "--no-progress", *args], fault)


def comparable(run: Path) -> dict:
    summary = json.loads((run / "summary.json").read_text())
    for key in (*WALL_CLOCK_KEYS, "resumed_from"):
        summary.pop(key)
    with (run / "metrics.csv").open() as f:
        rows = [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]
    return {"summary": json.dumps(summary, sort_keys=True), "metrics": rows}


def same_weights(a: Path, b: Path) -> bool:
    wa, wb = (torch.load(p, weights_only=True)["networks"] for p in (a, b))
    return all(torch.equal(wa[m][k], wb[m][k]) for m in wa for k in wa[m])


@pytest.fixture(scope="module")
def reference(tmp_path_factory, code_snapshot):
    run = tmp_path_factory.mktemp("ref") / "run"
    done = train([*TINY, "--out", str(run)])
    assert done.returncode == 0, done.stderr
    return run


def interrupt_and_resume(tmp_path, faults: list[tuple[str, int]], settings: tuple[str, ...] = ()
                         ) -> tuple[Path, list[str]]:
    """The first fault hits the fresh run, each next one a resume; a last resume finishes."""
    run, messages = tmp_path / "run", []
    for i, (fault, code) in enumerate(faults):
        args = [*TINY, *settings, "--out", str(run)] if i == 0 else ["--resume", str(run)]
        got = train(args, fault)
        assert got.returncode == code, f"{fault}: exit {got.returncode}\n{got.stderr[-2000:]}"
        messages.append(got.stderr)
    done = train(["--resume", str(run)])
    assert done.returncode == 0, done.stderr[-2000:]
    return run, messages


def assert_same_run(run: Path, reference: Path) -> None:
    assert comparable(run) == comparable(reference)
    for name in ("pearl.pt", "sac.pt"):
        assert same_weights(run / name, reference / name), name
    leftovers = [p.name for p in run.rglob(".tmp-*")]
    assert not leftovers, leftovers


def test_sigkill_anywhere_then_resume_gives_the_same_run(tmp_path, reference):
    faults = [
        ("baselines:1:KILL", KILLED),  # before any checkpoint
        ("before_rename/sac-000002.pt:1:KILL", KILLED),  # mid-write: temp file complete, not renamed
        ("pearl_iteration:3:KILL", KILLED),  # between checkpoints: iteration 3 is lost and redone
        ("before_state/pearl-000004.pt:1:KILL", KILLED),  # a checkpoint on disk that state.json does not name
        ("meta_test:1:KILL", KILLED),  # training done, final meta-test not
    ]
    # SAC before PEARL, not beside it: each fault's count then does not depend on how far the other thread ran
    # (on a loaded box PEARL could pass iteration 2 before SAC's checkpoint 2, and pearl_iteration:3 never came).
    # The reference trains them side by side: the same bytes either way.
    run, _ = interrupt_and_resume(tmp_path, faults, ("--set", "parallel_baseline=false"))
    assert_same_run(run, reference)
    summary = json.loads((run / "summary.json").read_text())
    assert len(summary["resumed_from"]) == len(faults)
    assert summary["resumed_from"][-1]["phase"] == "meta_test"
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["pearl-000004.pt", "sac-000004.pt"]


def test_sigterm_saves_at_the_iteration_and_resume_gives_the_same_run(tmp_path, reference):
    run, messages = interrupt_and_resume(tmp_path, [("pearl_iteration:1:TERM", INTERRUPTED),
                                                    ("meta_test:1:TERM", INTERRUPTED)])
    assert f"hhrc-train --resume {run}" in messages[0]
    state_after_first = json.loads((run / "summary.json").read_text())["resumed_from"][0]
    assert state_after_first["pearl_iteration"] >= 1  # saved at the end of the interrupted iteration
    assert_same_run(run, reference)


def test_two_sigints_stop_at_once_and_corrupt_nothing(tmp_path, reference):
    # Both faults on PEARL's (main) thread: how far the SAC thread runs beside it depends on the load, so a first
    # fault on SAC's thread let PEARL pass its iteration-2 checkpoint on a loaded box and the second never fired.
    run, messages = interrupt_and_resume(tmp_path, [("pearl_iteration:1:INT2", INTERRUPTED),
                                                    ("before_rename/pearl-000002.pt:1:INT2", INTERRUPTED)])
    for err in messages:  # a second signal used to abort with a traceback or "terminate called ..."
        assert "--resume" in err and "Traceback" not in err and "terminate called" not in err, err
    assert_same_run(run, reference)


def differences(a: Path, b: Path, limit: int = 8) -> list[str]:
    """The first places where two runs' ``comparable`` contents differ (summary keys, metrics cells)."""
    ca, cb = comparable(a), comparable(b)
    sa, sb = json.loads(ca["summary"]), json.loads(cb["summary"])
    out = [f"summary[{k!r}]: {sa.get(k)!r} != {sb.get(k)!r}" for k in sorted(sa.keys() | sb.keys())
           if json.dumps(sa.get(k)) != json.dumps(sb.get(k))]
    if len(ca["metrics"]) != len(cb["metrics"]):
        out.append(f"metrics.csv: {len(ca['metrics'])} rows != {len(cb['metrics'])}")
    for i, (ra, rb) in enumerate(zip(ca["metrics"], cb["metrics"])):
        out += [f"metrics.csv row {i} ({ra['phase']} iteration {ra['iteration']}) {k}: {ra[k]} != {rb.get(k)}"
                for k in ra if ra[k] != rb.get(k)]
    return out[:limit]


def test_runs_import_the_module_snapshot_of_hhrc_suite(code_snapshot):
    got = python(["-c", "import hhrc_suite.training.cli as m; print(m.__file__)"], timeout=120)
    assert got.returncode == 0, got.stderr[-2000:]
    assert Path(got.stdout.strip()).resolve().is_relative_to(code_snapshot.resolve()), got.stdout


def test_quick_seed_3_twice_gives_the_same_summary(tmp_path):
    """The reproducibility contract: no wall-clock budget (--quick has none), same command, same bytes."""
    runs = [tmp_path / "a", tmp_path / "b"]
    for run in runs:
        started = time.perf_counter()
        done = train(["--quick", "--seed", "3", "--out", str(run)])
        took = time.perf_counter() - started
        assert done.returncode == 0, f"run {run.name}: exit {done.returncode} after {took:.0f} s\n{done.stderr[-2000:]}"
    assert comparable(runs[0]) == comparable(runs[1]), "\n".join(differences(*runs))
    for name in ("pearl.pt", "sac.pt"):
        assert (runs[0] / name).read_bytes() == (runs[1] / name).read_bytes(), name
