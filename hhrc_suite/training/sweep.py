"""`hhrc-sweep`: one hhrc-train run per seed and config, on Ray (or serially), then an aggregate over seeds.

    hhrc-sweep --out SWEEP --seeds 0 1 2 --sweep pearl.kl_lambda=0.1,1.0 [--set iterations=50] [--quick]

The sweep folder::

    SWEEP/sweep.json                 what was asked (seeds, grid, base config): a rerun must match it
    SWEEP/base_config.json           the config every trial starts from (before its grid values and seed)
    SWEEP/<config>/seed<S>/          a run folder exactly like hhrc-train's (it is `hhrc-train --out` there)
    SWEEP/logs/<config>-seed<S>.log  the trial's output, every attempt appended
    SWEEP/summary.json               each trial's status, attempts and retries; the aggregate over seeds
    SWEEP/fig3.png, aggregate.png    returns over training with a band over seeds; IQM and mean with CIs

Each trial is a Ray task that runs hhrc-train (its `train_main`, the same code and
arguments as the command line) in the worker process. A trial whose worker died,
or whose hhrc-train failed, is retried with `--resume` on its run folder (up to
--max-retries times) and summary.json records each lost attempt. A finished trial (its run folder has summary.json) is
never run again: the same command started after an interruption continues.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import shutil
import signal
import sys
import threading
import time
import traceback
from contextlib import contextmanager, redirect_stderr, redirect_stdout
from dataclasses import asdict, dataclass, field
from pathlib import Path

from hhrc_suite.training.experiment import ExperimentConfig, quick_config
from hhrc_suite.training.files import atomic_write_text
from hhrc_suite.training.ray_support import FAULT_DIR_ENV, fault_point, run_jobs, say_serial, start_ray
from hhrc_suite.training.sweep_report import EVAL_FILE, aggregate, plot_sweep

BAD_INPUT_RC = 2  # hhrc-train's exit code for a config or input error: retrying cannot help
INTERRUPTED_RC = 130  # hhrc-train stopped by Ctrl-C (checkpoints saved)


@dataclass
class SweepSpec:
    seeds: list[int]
    grid: list[tuple[str, list]] = field(default_factory=list)  # (config key, values), crossed
    base: dict = field(default_factory=lambda: ExperimentConfig().to_dict())

    def configs(self) -> list[tuple[str, list[str]]]:
        """(name, --set overrides) of each point of the grid; "base" when there is no grid."""
        if not self.grid:
            return [("base", [])]
        keys = [k for k, _ in self.grid]
        out = []
        for values in itertools.product(*[v for _, v in self.grid]):
            sets = [f"{k}={json.dumps(v)}" for k, v in zip(keys, values)]
            out.append((",".join(f"{k}={compact(v)}" for k, v in zip(keys, values)), sets))
        return out

    def to_dict(self) -> dict:
        return {"seeds": self.seeds, "grid": [[k, v] for k, v in self.grid], "base": self.base}

    @classmethod
    def from_dict(cls, d: dict) -> "SweepSpec":
        return cls(seeds=[int(s) for s in d["seeds"]], grid=[(k, list(v)) for k, v in d["grid"]], base=d["base"])


def compact(value) -> str:
    return json.dumps(value, separators=(",", ":")).strip('"')


def parse_grid(items: list[str]) -> list[tuple[str, list]]:
    """`key=v1,v2` (each value JSON or a bare string) or `key=[v1, v2]` (a JSON list of the values)."""
    grid = []
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key or not raw:
            raise ValueError(f"--sweep {item!r}: expected key=v1,v2 or key=[v1, v2]")
        if raw.lstrip().startswith("["):
            try:
                values = json.loads(raw)
            except json.JSONDecodeError as err:
                raise ValueError(f"--sweep {key}: {raw!r} is not a JSON list ({err})") from None
        else:
            values = [_json_or_str(v) for v in raw.split(",")]
        if len(values) < 1 or len(set(map(json.dumps, values))) != len(values):
            raise ValueError(f"--sweep {key}: needs distinct values, got {raw!r}")
        grid.append((key, values))
    if len({k for k, _ in grid}) != len(grid):
        raise ValueError("--sweep: a key is given twice")
    return grid


def _json_or_str(raw: str):
    try:
        return json.loads(raw)
    except json.JSONDecodeError:
        return raw


@dataclass
class Trial:
    key: str  # "<config>/seed<S>": also the run folder, relative to the sweep folder
    config: str
    seed: int
    sets: list[str]
    run_dir: str
    log: str

    def train_argv(self, base_config: str) -> list[str]:
        argv = ["--config", base_config, "--seed", str(self.seed), "--out", self.run_dir, "--no-progress"]
        return argv + [a for s in self.sets for a in ("--set", s)]


def plan(spec: SweepSpec, root: Path) -> list[Trial]:
    """Every trial of the sweep, each config checked first (a bad value fails here, naming the field)."""
    base = ExperimentConfig.from_dict(spec.base)
    trials = []
    for name, sets in spec.configs():
        base.with_overrides(sets)  # raises ValueError naming the field
        for seed in spec.seeds:
            key = f"{name}/seed{seed}"
            trials.append(Trial(key, name, seed, sets, str(root / name / f"seed{seed}"),
                                str(root / "logs" / f"{name}-seed{seed}.log")))
    return trials


def run_trial(trial: dict, base_config: str) -> dict:
    """One attempt at a trial (in a Ray worker or in-process): hhrc-train, fresh or --resume, then the
    per-task meta-test the aggregate needs. Returns {"status": "finished" | "failed", ...}."""
    t = Trial(**trial)
    run = Path(t.run_dir)
    started = time.time()
    if not (run / "summary.json").exists():
        rc = _train(t, run, base_config)
        if rc != 0:
            return {"status": "failed", "returncode": rc, "pid": os.getpid(), "wall_s": time.time() - started}
    ensure_eval(run)
    return {"status": "finished", "returncode": 0, "pid": os.getpid(), "wall_s": time.time() - started}


def _train(t: Trial, run: Path, base_config: str) -> int:
    """hhrc-train in this process (a killed worker takes its run with it: nothing goes on writing
    into the folder that the retry resumes), its output appended to the trial's log."""
    from hhrc_suite.training.cli import train_main

    if (run / "state.json").exists():
        argv = ["--resume", str(run), "--no-progress"]
    else:
        if run.exists():  # died before training began (during the baselines): nothing worth keeping
            shutil.rmtree(run)
        run.parent.mkdir(parents=True, exist_ok=True)
        argv = t.train_argv(base_config)
    Path(t.log).parent.mkdir(parents=True, exist_ok=True)
    handlers = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    with open(t.log, "a") as log, redirect_stdout(log), redirect_stderr(log), _fault_watch(run):
        print(f"\n=== {time.strftime('%Y-%m-%d %H:%M:%S')} pid {os.getpid()}: hhrc-train {' '.join(argv)}", flush=True)
        try:
            rc = train_main(argv)
        except SystemExit as err:  # argparse's errors
            rc = err.code if isinstance(err.code, int) else 1
        except Exception:  # noqa: BLE001 - recorded in the log and the summary, the sweep goes on
            traceback.print_exc()
            rc = 1
        finally:
            for sig, handler in handlers.items():  # hhrc-train's own handlers must not outlive it here
                signal.signal(sig, handler)
        print(f"=== exit code {rc}", flush=True)
    return rc


@contextmanager
def _fault_watch(run: Path):
    """Tests: a thread that reaches the fault point "trial_running" once the run is under way."""
    stop = threading.Event()

    def watch():
        while not stop.wait(0.2):
            if (run / "state.json").exists():
                fault_point("trial_running")

    thread = threading.Thread(target=watch, daemon=True)
    if os.environ.get(FAULT_DIR_ENV):
        thread.start()
    try:
        yield
    finally:
        stop.set()


def ensure_eval(run: Path) -> dict:
    """The run's per-task held-out meta-test (what `hhrc-eval RUN` writes), computed once."""
    path = run / EVAL_FILE
    if path.exists():
        return json.loads(path.read_text())
    from hhrc_suite.training.evaluation import evaluate_checkpoint

    rollouts = int(json.loads((run / "config.json").read_text()).get("eval_rollouts", 1))
    result = evaluate_checkpoint(run, backend="symbolic", split="heldout", rollouts=rollouts)
    atomic_write_text(path, json.dumps(result, indent=1, default=float))
    return result


def retry_reason(result: dict) -> str | None:
    if result["status"] == "finished" or result["returncode"] == BAD_INPUT_RC:
        return None
    return f"hhrc-train exited with code {result['returncode']}"


class Sweep:
    """The sweep folder: its spec, trials and summary (rewritten after every event, atomically)."""

    def __init__(self, root: Path, spec: SweepSpec):
        self.root, self.spec = Path(root), spec
        self.root.mkdir(parents=True, exist_ok=True)
        self._check_spec()
        self.base_config = str(self.root / "base_config.json")
        atomic_write_text(self.base_config, json.dumps(spec.base, indent=1))
        self.trials = plan(spec, self.root)
        old = self._read("summary.json") or {}
        self.record = {t.key: {**asdict(t), "status": "pending", "attempts": 0, "lost_attempts": []}
                       for t in self.trials}
        for key, prev in old.get("trials", {}).items():  # earlier invocations' history is kept
            if key in self.record:
                self.record[key]["attempts"] = prev.get("attempts", 0)
                self.record[key]["lost_attempts"] = prev.get("lost_attempts", [])

    def _read(self, name: str):
        path = self.root / name
        return json.loads(path.read_text()) if path.exists() else None

    def _check_spec(self) -> None:
        saved = self._read("sweep.json")
        if saved is not None and saved != json.loads(json.dumps(self.spec.to_dict())):
            raise ValueError(f"{self.root} holds another sweep (its sweep.json differs from these arguments): "
                             f"continue it with --resume {self.root}, or pass another --out")
        atomic_write_text(self.root / "sweep.json", json.dumps(self.spec.to_dict(), indent=1))

    def todo(self) -> list[Trial]:
        """Trials not finished yet; finished ones (run folder with summary.json) are marked skipped."""
        out = []
        for t in self.trials:
            if (Path(t.run_dir) / "summary.json").exists() and (Path(t.run_dir) / EVAL_FILE).exists():
                if self.record[t.key]["status"] == "pending":
                    self.record[t.key]["status"] = "skipped (finished before)"
            else:
                out.append(t)
        return out

    def started(self, key: str) -> None:
        rec = self.record[key]
        rec["attempts"] += 1
        rec["status"] = "running"
        self.save()

    def finished(self, key: str, result: dict) -> None:
        rec = self.record[key]
        rec.update(status=result["status"], returncode=result["returncode"], wall_s=round(result["wall_s"], 1))
        self.save()

    def lost(self, key: str, error: str, retried: bool) -> None:
        rec = self.record[key]
        rec["lost_attempts"].append({"attempt": rec["attempts"], "error": error, "retried": retried,
                                     "at": time.strftime("%Y-%m-%d %H:%M:%S")})
        rec["status"] = "retrying" if retried else "failed"
        self.save()

    def save(self, extra: dict | None = None) -> dict:
        summary = {"sweep": self.spec.to_dict(), "trials": self.record,
                   "retried_trials": sorted(k for k, r in self.record.items() if r["lost_attempts"]),
                   **(extra or {})}
        atomic_write_text(self.root / "summary.json", json.dumps(summary, indent=1, default=float))
        return summary


def execute(sweep: Sweep, ray, max_retries: int, cpus_per_trial: float) -> None:
    """Run the trials not finished yet: as Ray tasks (``ray`` given) or one after another here."""
    todo = {t.key: asdict(t) for t in sweep.todo()}
    if not todo:
        return
    if ray is None:
        for key, trial in todo.items():
            for attempt in range(max_retries + 1):
                sweep.started(key)
                result = run_trial(trial, sweep.base_config)
                if result["returncode"] == INTERRUPTED_RC:  # Ctrl-C here stops the sweep, not the trial
                    sweep.finished(key, result)
                    raise KeyboardInterrupt
                reason = retry_reason(result)
                if reason is None:
                    break
                sweep.lost(key, reason, retried=attempt < max_retries)
            sweep.finished(key, result)
        return
    # Ray's own retries are off (max_retries=0): run_jobs resubmits, so that each lost attempt is recorded.
    task = ray.remote(num_cpus=cpus_per_trial, max_retries=0)(run_trial)

    def submit(key, slot):
        sweep.started(key)
        return task.remote(todo[key], sweep.base_config)

    run_jobs(ray, list(todo), submit, slots=len(todo), max_retries=max_retries,
             on_result=sweep.finished, on_retry=lambda r: sweep.lost(r.job, r.error, r.retried),
             retry_reason=retry_reason)


def run_sweep(spec: SweepSpec, root: Path, num_cpus: int | None = None, address: str | None = None,
              max_retries: int = 2, cpus_per_trial: float = 1.0, serial: bool = False,
              bootstrap_reps: int = 2000) -> dict:
    """Run (or continue) the sweep in ``root``; returns its summary (also SWEEP/summary.json)."""
    sweep = Sweep(root, spec)
    ray = None if serial else start_ray(num_cpus=num_cpus, address=address, quiet=True)
    executor = "ray" if ray is not None else "serial"
    if ray is None and not serial:
        say_serial(f"the {len(sweep.trials)} trials")
    started = time.perf_counter()
    execute(sweep, ray, max_retries, cpus_per_trial)
    finished = [t for t in sweep.trials if sweep.record[t.key]["status"] in ("finished", "skipped (finished before)")]
    agg = aggregate(finished, reps=bootstrap_reps)
    plots = plot_sweep(finished, agg, Path(root)) if finished else []
    return sweep.save({"executor": executor, "wall_s": round(time.perf_counter() - started, 1),
                       "n_finished": len(finished), "n_failed": len(sweep.trials) - len(finished),
                       "aggregate": agg, "plots": plots})


def base_config(args, parser) -> dict:
    if args.config:
        try:
            cfg = ExperimentConfig.from_dict(json.loads(Path(args.config).read_text()))
        except (OSError, json.JSONDecodeError) as err:
            parser.error(f"--config {args.config}: {err}")
    else:
        cfg = quick_config() if args.quick else ExperimentConfig()
    return cfg.with_overrides(args.overrides).to_dict()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="hhrc-sweep", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, help="sweep folder (a new one, or the same one to continue)")
    parser.add_argument("--resume", type=Path, metavar="SWEEP", help="continue SWEEP with its own sweep.json")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--sweep", dest="grid", action="append", default=[], metavar="KEY=V1,V2",
                        help="a config field and its values (repeat to cross several), e.g. pearl.kl_lambda=0.1,1.0")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a field of every trial's config (as hhrc-train --set)")
    parser.add_argument("--config", type=Path, help="base ExperimentConfig JSON (default: hhrc-train's)")
    parser.add_argument("--quick", action="store_true", help="base config: hhrc-train --quick")
    parser.add_argument("--num-cpus", type=int, default=None, help="CPUs of the local Ray instance (default: all)")
    parser.add_argument("--cpus-per-trial", type=float, default=1.0)
    parser.add_argument("--address", help="join this Ray cluster (e.g. auto, or ray://host:10001) instead")
    parser.add_argument("--max-retries", type=int, default=2, help="retries of a trial whose worker or run died")
    parser.add_argument("--serial", action="store_true", help="no Ray: one trial after another in this process")
    parser.add_argument("--bootstrap-reps", type=int, default=2000, help="stratified bootstrap samples (rliable)")
    args = parser.parse_args(argv)
    if bool(args.out) == bool(args.resume):
        parser.error("give one of --out SWEEP (new, or the same command again) and --resume SWEEP")
    if args.max_retries < 0 or args.cpus_per_trial <= 0 or (args.num_cpus is not None and args.num_cpus < 1):
        parser.error("--max-retries must be >= 0, --cpus-per-trial > 0, --num-cpus >= 1")
    try:
        if args.resume:
            path = args.resume / "sweep.json"
            if not path.exists():
                raise FileNotFoundError(f"--resume {args.resume}: no sweep.json (not a sweep folder?)")
            root, spec = args.resume, SweepSpec.from_dict(json.loads(path.read_text()))
        else:
            root, spec = args.out, SweepSpec(seeds=args.seeds, grid=parse_grid(args.grid),
                                             base=base_config(args, parser))
        summary = run_sweep(spec, root, args.num_cpus, args.address, args.max_retries, args.cpus_per_trial,
                            args.serial, args.bootstrap_reps)
    except (ValueError, FileNotFoundError) as err:
        print(f"hhrc-sweep: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        where = args.resume or args.out
        print(f"\nhhrc-sweep: interrupted; finished trials are kept: run the same command again "
              f"(or hhrc-sweep --resume {where}) to continue", file=sys.stderr)
        return 130
    print_summary(summary, root)
    return 0 if summary["n_failed"] == 0 else 1


def print_summary(summary: dict, root: Path) -> None:
    print(f"sweep {root}: {summary['n_finished']} of {len(summary['trials'])} trials finished "
          f"({summary['executor']}, {summary['wall_s']:.0f} s)")
    for key, rec in summary["trials"].items():
        lost = f", {len(rec['lost_attempts'])} lost attempt(s) retried" if rec["lost_attempts"] else ""
        print(f"  {key}: {rec['status']} after {rec['attempts']} attempt(s){lost}")
    for name, agg in summary["aggregate"].get("configs", {}).items():
        iqm = agg.get("heldout_score_iqm", {})
        ci = iqm.get("ci95")
        ci_text = f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else ""
        print(f"  {name}: held-out score IQM {iqm.get('value', float('nan')):.3f}{ci_text} over "
              f"{agg['n_seeds']} seeds; held-out return {agg['heldout_return']['mean']:.2f} "
              f"+- {agg['heldout_return']['std']:.2f}")
    for plot in summary.get("plots", []):
        print(f"  plot: {plot}")


if __name__ == "__main__":
    sys.exit(main())
