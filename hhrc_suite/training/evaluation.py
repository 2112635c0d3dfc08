"""Meta-test a checkpoint in the symbolic or the physics body.

Both backends run the trainer's own `meta_test`; only the environment factory
differs: the batched numpy body for "symbolic", one `hhrc/Build-v0` (MuJoCo)
environment per task behind `GymEnvsAsBatch` for "physics". The physics body, and
either body with ``workers`` given, meta-test task by task on random streams of each
task's own (`ray_eval`): the same returns in this process or over Ray workers.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hhrc_suite.tasks import TaskDistribution
from hhrc_suite.training.config import (META_TEST_FIELDS, ConfigError, check_meta_test_settings,
                                        with_meta_test_settings)
from hhrc_suite.training.experiment import evaluate_baselines, load_tasks
from hhrc_suite.training.pearl import PearlTrainer
from hhrc_suite.training.files import atomic_write_text
from hhrc_suite.training.scores import CONTEXT_EPISODES, CURVE_EPISODES, EVAL_SEED, meta_test_scores, oracle_reference


def physics_env_factory(tasks, seed):
    import gymnasium as gym

    import hhrc_suite  # noqa: F401  (registers hhrc/Build-v0)
    from hhrc_suite.environments.adapters import GymEnvsAsBatch

    return GymEnvsAsBatch(lambda task: gym.make("hhrc/Build-v0", task=task), tasks, seed)


def resolve_target(target: Path) -> tuple[Path, Path | None]:
    """(checkpoint, run folder or None) for a run folder or a checkpoint file."""
    target = Path(target)
    if target.is_dir():
        ckpt = target / "pearl.pt"
        if not ckpt.exists():
            raise FileNotFoundError(f"{target}: no pearl.pt in this folder (is it a run folder?)")
        return ckpt, target
    if not target.exists():
        raise FileNotFoundError(f"{target}: no such run folder or checkpoint")
    return target, None


def evaluate_checkpoint(target, backend: str = "symbolic", split: str = "heldout", n_tasks: int | None = None,
                        rollouts: int = 1, seed: int = 0, meta_test_settings: dict | None = None,
                        workers: int | None = None, address: str | None = None) -> dict:
    """Meta-test a checkpoint. ``meta_test_settings``: PearlConfig fields that change how it acts at
    meta-test and not what was trained (``config.META_TEST_FIELDS``); the others keep the checkpoint's.
    ``workers``: meta-test the tasks over that many Ray workers (serially without ray), ``address``
    a Ray cluster to join."""
    if backend not in ("symbolic", "physics"):
        raise ConfigError(f"backend: 'symbolic' or 'physics', got {backend!r}")
    if n_tasks is not None and (isinstance(n_tasks, bool) or not isinstance(n_tasks, int) or n_tasks < 1):
        raise ConfigError(f"n_tasks: must be an integer >= 1 (or None for all), got {n_tasks!r}")
    if isinstance(rollouts, bool) or not isinstance(rollouts, int) or rollouts < 1:
        raise ConfigError(f"rollouts: must be an integer >= 1, got {rollouts!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ConfigError(f"workers: must be an integer >= 1, got {workers!r}")
    settings = dict(meta_test_settings or {})
    check_meta_test_settings(settings)  # before any work
    ckpt, run = resolve_target(target)
    if run is not None and (run / "tasks.json").exists():
        tasks = load_tasks(run / "tasks.json")[split]
        baselines = None
        if (run / "baselines.json").exists():
            saved = json.loads((run / "baselines.json").read_text())
            key = split if split in ("heldout", "validation") else "train"
            if key in saved and len(saved[key]["oracle"]) >= min(len(tasks), n_tasks or len(tasks)):
                baselines = saved[key]
    else:
        tasks = TaskDistribution.default().sample_many(np.random.default_rng(seed), n_tasks or 20, split)
        baselines = None
    if n_tasks is not None:
        tasks = tasks[:n_tasks]
    if baselines is None:
        baselines = evaluate_baselines(tasks, episodes=10, seed=seed * 7919 + 50_000)
    baselines = {k: v[: len(tasks)] for k, v in baselines.items()}
    trainer = PearlTrainer.from_checkpoint(ckpt, tasks[:1])
    trainer.cfg = with_meta_test_settings(trainer.cfg, settings)
    per_task = None
    if backend == "physics" or workers is not None:
        # each task on its own streams from (seed, task index): the same returns for any number of
        # workers; the symbolic body without workers stays batched, as in training
        from hhrc_suite.training.ray_eval import FixedReturns, per_task_meta_test

        per_task = per_task_meta_test(ckpt, tasks, backend, settings, rollouts, EVAL_SEED, workers or 1, address)
        scores = meta_test_scores(FixedReturns(per_task["returns"]), tasks, baselines, rollouts)
    else:
        scores = meta_test_scores(trainer, tasks, baselines, rollouts)
    result = {
        "backend": backend,
        "split": split,
        "n_tasks": len(tasks),
        "checkpoint": str(ckpt),
        "seed": EVAL_SEED,
        "meta_test": {k: getattr(trainer.cfg, k) for k in sorted(META_TEST_FIELDS)},
        "return_curve": scores["curve"],
        "score_curve": scores["score_curve"],
        "final_return": scores["final_return"],
        "normalized_score": scores["score"],
        "per_task_final_return": scores["returns"][:, -1].tolist(),
        "random_return": float(np.mean(baselines["random"])),
        "oracle_return": float(np.mean(oracle_reference(baselines))),
        "greedy_oracle_return": float(np.mean(baselines["oracle"])),
        "theoretical_max": float(np.mean(baselines["theoretical_max"])),
    }
    result["random_streams"] = "per task" if per_task else "batched"
    if per_task is not None:
        result.update(executor=per_task["executor"], workers=per_task["workers"], retries=per_task["retries"])
    if backend == "physics":
        reasons = per_task["physical_failures"]
        result["physical_failures"] = {r: reasons.count(r) for r in sorted(set(reasons))}
        result["high_level_steps"] = per_task["high_level_steps"]
        result["physical_failures_per_step"] = len(reasons) / max(per_task["high_level_steps"], 1)
    return result


def meta_test_sequences(trainer, tasks, sequences: int = 1, rollouts: int = 1) -> np.ndarray:
    """(tasks, 4) returns after 0..3 context episodes, the mean over ``sequences`` independent context
    sequences per task (the tasks repeated in one batch; each sequence with ``rollouts`` rollouts per
    context step, the first of which becomes its next context episode). ``sequences=1`` is exactly the
    run's own final meta-test (`scores.meta_test_scores`)."""
    if isinstance(sequences, bool) or not isinstance(sequences, int) or sequences < 1:
        raise ConfigError(f"sequences: must be an integer >= 1, got {sequences!r}")
    batch = list(tasks) * sequences
    returns = trainer.meta_test(batch, n_context_episodes=CONTEXT_EPISODES, n_eval_rollouts=rollouts, seed=EVAL_SEED)
    return returns.reshape(sequences, len(tasks), -1).mean(axis=0)


def rescore_run(run, sequences: int = 8, rollouts: int | None = None, out_name: str | None = "meta_test_8.json",
                learners=("pearl", "sac"), splits=("heldout", "validation")) -> dict:
    """Meta-test a finished run folder's final checkpoints (RUN/<learner>.pt) again on its own fixed
    tasks (RUN/tasks.json), ``sequences`` context sequences per task, and write RUN/<out_name> in
    meta_test.json's shape ({"context_episodes": [0..3], split: {learner: (tasks x 4) returns}}).
    ``rollouts``: per context step (default: the run's ``eval_rollouts``); the meta-test settings
    (temperature, prior/posterior mean) stay each checkpoint's own. Nothing is retrained."""
    run = Path(run)
    if rollouts is None:
        rollouts = int(json.loads((run / "config.json").read_text()).get("eval_rollouts", 1))
    tasks = load_tasks(run / "tasks.json")
    result: dict = {"context_episodes": list(CURVE_EPISODES)}
    for split in splits:
        if not tasks.get(split):
            continue
        result[split] = {}
        for learner in learners:
            trainer = PearlTrainer.from_checkpoint(run / f"{learner}.pt", tasks[split][:1])
            result[split][learner] = meta_test_sequences(trainer, tasks[split], sequences, rollouts).tolist()
    result["sequences"], result["rollouts"], result["seed"] = sequences, rollouts, EVAL_SEED
    if out_name:
        atomic_write_text(run / out_name, json.dumps(result))  # like every run-folder file: no half-written JSON
    return result


def rescore_main(argv=None) -> int:
    """python -m hhrc_suite.training.evaluation RUN [RUN ...] --sequences 8 --out meta_test_8.json"""
    import argparse

    parser = argparse.ArgumentParser(description=rescore_run.__doc__)
    parser.add_argument("runs", type=Path, nargs="+", metavar="RUN")
    parser.add_argument("--sequences", type=int, default=8, help="context sequences per task")
    parser.add_argument("--rollouts", type=int, default=None, help="per context step (default: the run's eval_rollouts)")
    parser.add_argument("--out", default="meta_test_8.json", help="file name written inside each run folder")
    args = parser.parse_args(argv)
    for run in args.runs:
        r = rescore_run(run, args.sequences, args.rollouts, args.out)
        curve = np.mean(r["heldout"]["pearl"], axis=0)
        print(f"{run}: test PEARL after 0..3: " + " ".join(f"{c:.2f}" for c in curve), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(rescore_main())
