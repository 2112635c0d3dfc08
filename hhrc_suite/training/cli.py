"""Command lines: `hhrc-train` (meta-train on the built-in default) and `hhrc-eval`.

Bad input (a config error, a corrupt checkpoint, a task file that cannot be built) ends with one
line on stderr and exit code 2; an interrupted run with 130 and the command that resumes it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from hhrc_suite.training.experiment import ConfigError, ExperimentConfig, quick_config

SUMMARY_KEYS = ("heldout_return", "train_return", "theoretical_max", "oracle_return", "non_adaptive_return",
                "random_return", "heldout_normalized_score", "train_normalized_score", "gap_closed")


class OneLineParser(argparse.ArgumentParser):
    """argparse, with its errors on one line (no usage block), exit code 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def input_errors() -> tuple[type[BaseException], ...]:
    """What a CLI reports as one line: bad config, checkpoint, task file or run folder; missing files.
    Other errors are bugs and keep their traceback."""
    from hhrc_suite.tasks import TaskSpecError
    from hhrc_suite.training.checkpoint import CheckpointError
    from hhrc_suite.training.config import ConfigError
    from hhrc_suite.training.files import RunFolderError

    return (ConfigError, CheckpointError, TaskSpecError, RunFolderError, FileNotFoundError, FileExistsError)


def _print_summary(summary: dict) -> None:
    for key in SUMMARY_KEYS:
        value = summary.get(key)
        print(f"  {key:>26s}: {value:9.3f}" if isinstance(value, float) else f"  {key:>26s}: {value}")
    curve = summary.get("adaptation", {}).get("heldout_return")
    if curve:
        print("  held-out return after 0,1,2,3 context episodes: " + ", ".join(f"{c:.2f}" for c in curve))


def _train_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="hhrc-train",
        description="Meta-train discrete PEARL on TaskDistribution.default() and meta-test it on held-out tasks.",
    )
    parser.add_argument("--config", type=Path, help="ExperimentConfig JSON (a run's config.json works)")
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config field, e.g. --set iterations=100 --set pearl.kl_lambda=1.0")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<date>-<time>-seed<seed>)")
    parser.add_argument("--seed", type=int, help="seed of tasks, baselines and networks")
    parser.add_argument("--device", help="torch device, e.g. cuda (default: the config's, cpu)")
    parser.add_argument("--resume", type=Path, metavar="RUN",
                        help="continue the run in RUN from its last checkpoints (with --set/--device: runtime "
                             "settings only)")
    parser.add_argument("--overwrite", action="store_true",
                        help="with --resume of a finished run: redo its final meta-test, overwrite summary.json")
    parser.add_argument("--quick", action="store_true", help="a tiny run (smoke test, well under a minute)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def requested_config(args) -> ExperimentConfig | None:
    """The config the arguments ask for; None for a plain --resume (the run's own)."""
    if args.resume:
        if args.config or args.quick:
            raise ConfigError("--resume: a run continues with its own config.json; drop --config/--quick")
        if not args.overrides and args.seed is None and not args.device:
            return None
        saved = Path(args.resume) / "config.json"
        if not saved.exists():
            raise FileNotFoundError(f"--resume: {args.resume} has no config.json (not a run folder?)")
        cfg = ExperimentConfig.from_dict(json.loads(saved.read_text()))
    elif args.config:
        try:
            cfg = ExperimentConfig.from_dict(json.loads(args.config.read_text()))
        except (OSError, json.JSONDecodeError) as err:
            raise ConfigError(f"--config {args.config}: {err}") from None
    else:
        cfg = quick_config() if args.quick else ExperimentConfig()
    if args.seed is not None:
        cfg.seed = args.seed
        cfg.pearl.seed = args.seed
    if args.device:
        args.overrides = [*args.overrides, f"pearl.device={json.dumps(args.device)}"]
    return cfg.with_overrides(args.overrides)  # validates every field


def train_main(argv=None) -> int:
    args = _train_parser().parse_args(argv)
    from hhrc_suite.training.loop import Interrupted, run_experiment

    try:
        cfg = requested_config(args)
        run_dir = args.resume or args.out or Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-seed{cfg.seed}"
        print(f"run folder: {run_dir}")
        summary = run_experiment(cfg, run_dir, resume=bool(args.resume), progress=not args.no_progress,
                                 overwrite=args.overwrite)
    except Interrupted as msg:
        print(f"\n{msg}", file=sys.stderr)
        return 130
    except input_errors() as err:
        print(f"hhrc-train: error: {err}", file=sys.stderr)
        return 2
    print(f"done in {summary['wall_time_s']:.0f} s ({summary['machine']})")
    _print_summary(summary)
    print(f"plots: {Path(run_dir) / 'fig3.png'}, {Path(run_dir) / 'adaptation.png'}")
    return 0


def eval_main(argv=None) -> int:
    parser = OneLineParser(
        prog="hhrc-eval",
        description="Meta-test a trained policy: return after 0..3 context episodes, per backend.",
    )
    parser.add_argument("target", type=Path, metavar="RUN_OR_CHECKPOINT")
    parser.add_argument("--backend", choices=["symbolic", "physics"], default="symbolic")
    parser.add_argument("--split", choices=["heldout", "validation", "train"], default="heldout")
    parser.add_argument("--n-tasks", type=int, default=None, help="first N tasks of the split (default: all)")
    parser.add_argument("--rollouts", type=int, default=1, help="rollouts per context step")
    parser.add_argument("--seed", type=int, default=0, help="tasks' seed when the target is a bare checkpoint")
    parser.add_argument("--out", type=Path, help="write the results as JSON here")
    parser.add_argument("--temperature", type=float, default=None,
                        help="meta-test action temperature (default: the checkpoint's eval_temperature)")
    parser.add_argument("--prior-mean", action="store_true",
                        help="first episode on the prior mean z = 0 rather than a prior sample "
                             "(default: the checkpoint's eval_prior_mean)")
    parser.add_argument("--posterior-mean", action="store_true",
                        help="after the first episode, act on the posterior mean of z rather than a sample "
                             "(default: the checkpoint's eval_posterior_mean)")
    parser.add_argument("--online-context", action="store_true",
                        help="re-infer z after every step from the context and the episode so far "
                             "(default: the checkpoint's eval_online_context)")
    parser.add_argument("--workers", type=int, default=None,
                        help="meta-test the tasks over N Ray workers, each task on its own random streams (the "
                             "same returns for any N; serially without ray installed). Physics is always task by task")
    parser.add_argument("--address", help="with --workers: join this Ray cluster (default: Ray on this machine)")
    args = parser.parse_args(argv)
    from hhrc_suite.training.evaluation import evaluate_checkpoint

    try:
        # only what was asked for: the rest stays as the checkpoint's config has it
        settings = {k: v for k, v in (("eval_prior_mean", args.prior_mean or None),
                                      ("eval_posterior_mean", args.posterior_mean or None),
                                      ("eval_online_context", args.online_context or None),
                                      ("eval_temperature", args.temperature)) if v is not None}
        result = evaluate_checkpoint(args.target, args.backend, args.split, args.n_tasks, args.rollouts, args.seed,
                                     meta_test_settings=settings, workers=args.workers, address=args.address)
    except input_errors() as err:
        print(f"hhrc-eval: error: {err}", file=sys.stderr)
        return 2
    curve = ", ".join(f"{c:.2f}" for c in result["return_curve"])
    print(f"{args.backend} backend, {result['n_tasks']} {args.split} tasks")
    print("  meta-test settings: " + ", ".join(f"{k}={v}" for k, v in result["meta_test"].items()))
    print(f"  return after 0,1,2,3 context episodes: {curve}")
    print(f"  normalised score (final): {result['normalized_score']:.3f}")
    for key in ("random_return", "oracle_return", "theoretical_max"):
        print(f"  {key}: {result[key]:.2f}")
    if "physical_failures" in result:
        print(f"  physical failures: {result['physical_failures']}")
    if "executor" in result:
        retried = f", {len(result['retries'])} task(s) retried after a worker died" if result["retries"] else ""
        print(f"  per-task random streams, {result['executor']} over {result['workers']} worker(s){retried}")
    out = args.out or (args.target / f"eval_{args.backend}_{args.split}.json" if args.target.is_dir() else None)
    if out:
        Path(out).write_text(json.dumps(result, indent=1, default=float))
        print(f"  written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(train_main())
