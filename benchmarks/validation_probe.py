"""Score learner probes on the VALIDATION region only (never test), the headline's way.

    python benchmarks/validation_probe.py RUN [RUN ...] [--rollouts R] [--refs benchmarks/results/headline_references.json]
        [--paired-with BASE_RUN ...] [--json OUT] [--training-context] [--meta-test KEY=VALUE ...]

Per run (a finished `hhrc-train` folder with meta_test.json): the validation return after 0..3 context
episodes, the cumulative return, and the share of the cumulative gap from the best context-free policy
to the Bayes-adaptive reference that it closes (IQM over the 40 tasks with its 95% stratified bootstrap
interval, rliable, as `headline.py`), then the same over all the runs given (seeds x tasks). Test scores
are not read: a probe's choice is made on validation alone. ``--meta-test eval_online_context=true``: the
candidate runs meta-test with that setting (``config.META_TEST_FIELDS``; the baseline runs as trained).

``--rollouts R`` (R > 1) meta-tests each run's pearl.pt again on validation with R rollouts per context
step (the humans' seed of every meta-test; the context grows by the first rollout of each step), which
averages out more of the episodes' noise (``--sequences N``: N independent context sequences, averaged;
the context episodes of one sequence are single episodes, so one sequence stays noisy): a training run's own final meta-test (`eval_rollouts` = 2)
and 8 rollouts gave one checkpoint's cumulative return 27 points apart (docs/training.md, 2026-12-24).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from hhrc_suite.training.aggregate import aggregate, gap_closed  # noqa: E402


def validation_returns(run: Path, rollouts: int = 1, sequences: int = 1, training_context: bool = False,
                       settings: dict | None = None) -> np.ndarray:
    """(tasks, 4) PEARL returns on validation after 0..3 context episodes (meta_test.json's, or the mean
    of ``sequences`` fresh meta-tests, humans' seeds EVAL_SEED + i, with ``rollouts`` rollouts per
    context step). ``training_context``: the context episodes as training collects them instead
    (`meta_test_training_context`)."""
    if rollouts <= 1 and sequences <= 1 and not training_context and not settings:
        return np.asarray(json.loads((Path(run) / "meta_test.json").read_text())["validation"]["pearl"], float)
    from hhrc_suite.training.experiment import load_tasks
    from hhrc_suite.training.config import with_meta_test_settings
    from hhrc_suite.training.pearl import PearlTrainer
    from hhrc_suite.training.scores import CONTEXT_EPISODES, EVAL_SEED

    tasks = load_tasks(Path(run) / "tasks.json")["validation"]
    trainer = PearlTrainer.from_checkpoint(Path(run) / "pearl.pt", tasks[:1])
    trainer.cfg = with_meta_test_settings(trainer.cfg, settings or {})
    if training_context:
        return np.mean([meta_test_training_context(trainer, tasks, CONTEXT_EPISODES, rollouts, EVAL_SEED + i)
                        for i in range(sequences)], axis=0)
    return np.mean([trainer.meta_test(tasks, n_context_episodes=CONTEXT_EPISODES, n_eval_rollouts=rollouts,
                                      seed=EVAL_SEED + i) for i in range(sequences)], axis=0)


def meta_test_training_context(trainer, tasks, n_context: int, rollouts: int, seed: int) -> np.ndarray:
    """`PearlTrainer.meta_test`, but each context episode is an extra episode collected as training fills
    its context buffer (z ~ prior, actions at T = 1), not the evaluated episode (z ~ posterior, T = eval):
    (tasks, n_context + 1) returns of the evaluated episodes after 0..n_context such context episodes."""
    from hhrc_suite.training.buffers import MultiTaskBuffer

    n, temp = len(tasks), trainer.cfg.eval_temperature
    env, ids = trainer.env_for(tasks), np.arange(n)
    context = MultiTaskBuffer(n, max(n_context, 1) * env.max_horizon, trainer.obs_dim, trainer.n_actions)
    out, first = np.zeros((n, n_context + 1)), True
    for k in range(n_context + 1):
        for _ in range(rollouts):
            z = trainer.sample_z(n) if k == 0 else trainer.sample_z(n, *context.all(ids))
            out[:, k] += trainer.rollout(env, z, temperature=temp, seed=seed if first else None)[2] / rollouts
            first = False
        if k < n_context:
            tr, valid, _ = trainer.rollout(env, trainer.sample_z(n), temperature=1.0)
            context.add_rollouts(ids, tr, valid)
    return out


def gap_matrix(R: np.ndarray, ref: dict) -> np.ndarray:
    """R (runs, tasks, 4) -> (runs, tasks) share of the cumulative gap closed."""
    cf, bayes = np.asarray(ref["best_context_free"]), np.asarray(ref["bayes_adaptive"])
    return gap_closed(R.sum(axis=2), 4 * cf, bayes.sum(axis=1))


def score(R: np.ndarray, ref: dict) -> dict:
    """R (runs, tasks, 4) -> curve, cumulative, cumulative gap closed (IQM and CI), after 3 minus after 1."""
    g = aggregate(gap_matrix(R, ref))
    d31 = aggregate(R[:, :, 3] - R[:, :, 1])
    return {"curve": R.mean(axis=(0, 1)).round(2).tolist(), "cumulative": round(float(R.sum(axis=2).mean()), 2),
            "gap_closed_cumulative_iqm": round(g["iqm"], 3), "ci": [round(x, 3) for x in g["iqm_ci"]],
            "return_3_minus_1": round(d31["mean"], 2), "return_3_minus_1_ci": [round(x, 2) for x in d31["mean_ci"]]}


def paired(R: np.ndarray, B: np.ndarray, ref: dict) -> dict:
    """Candidate runs R against baseline runs B of the same seeds (runs, tasks, 4): the per (seed, task)
    difference of the cumulative gap closed, its IQM and mean with 95% stratified bootstrap intervals."""
    d = aggregate(gap_matrix(R, ref) - gap_matrix(B, ref))
    return {k: (round(v, 3) if isinstance(v, float) else [round(x, 3) for x in v])
            for k, v in d.items() if k in ("iqm", "iqm_ci", "mean", "mean_ci")}


def meta_test_setting(text: str) -> tuple[str, object]:
    """KEY=VALUE (VALUE a JSON literal: true, 0.1) for one of ``config.META_TEST_FIELDS``."""
    from hhrc_suite.training.config import META_TEST_FIELDS

    key, sep, value = text.partition("=")
    if not sep or key not in META_TEST_FIELDS:
        raise argparse.ArgumentTypeError(f"{text!r}: want KEY=VALUE with KEY one of {sorted(META_TEST_FIELDS)}")
    try:
        return key, json.loads(value)
    except json.JSONDecodeError:
        raise argparse.ArgumentTypeError(f"{text!r}: VALUE must be a JSON literal (true, false, 0.1)") from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--rollouts", type=int, default=1)
    ap.add_argument("--sequences", type=int, default=1, help="independent context sequences per task, averaged")
    ap.add_argument("--refs", default=str(ROOT / "benchmarks/results/headline_references.json"))
    ap.add_argument("--paired-with", nargs="+", default=None, metavar="RUN",
                    help="baseline runs, one per candidate run in the same (seed) order, scored the same way")
    ap.add_argument("--json", default=None, help="write the scores here")
    ap.add_argument("--training-context", action="store_true",
                    help="context episodes as training collects them (z ~ prior, T = 1), not the evaluated ones")
    ap.add_argument("--meta-test", dest="settings", action="append", default=[], type=meta_test_setting,
                    metavar="KEY=VALUE", help="meta-test the candidate runs with this setting (baselines as trained)")
    args = ap.parse_args(argv)
    ref = json.loads(Path(args.refs).read_text())["validation"]
    settings = dict(args.settings)
    mats = [validation_returns(Path(r), args.rollouts, args.sequences, args.training_context, settings)
            for r in args.runs]
    for run, m in zip(args.runs, mats):
        print(run, json.dumps(score(m[None], ref)))
    out = {"runs": args.runs, "rollouts": args.rollouts, "sequences": args.sequences,
           "training_context": args.training_context, "meta_test_settings": settings,
           "all": score(np.stack(mats), ref)}
    if len(mats) > 1:
        print("all", json.dumps(out["all"]))
    if args.paired_with:
        if len(args.paired_with) != len(args.runs):
            raise SystemExit("--paired-with: one baseline run per candidate run")
        base = np.stack([validation_returns(Path(r), args.rollouts, args.sequences, args.training_context)
                         for r in args.paired_with])
        out["baseline_runs"], out["baseline"] = args.paired_with, score(base, ref)
        out["paired_gap_closed_difference"] = paired(np.stack(mats), base, ref)
        print("baseline", json.dumps(out["baseline"]))
        print("candidate minus baseline, paired", json.dumps(out["paired_gap_closed_difference"]))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
