"""How the meta-test action temperature changes the validation score of trained policies.

    python benchmarks/eval_temperature.py RUN [RUN ...] [--temperatures 1 0.3 0.1 0] [--prior-mean] [--posterior-mean]
                                          [--split validation] [--out benchmarks/results/eval_temperature.json]

For each run folder, meta-tests its PEARL checkpoint (pearl.pt) and its
non-adaptive SAC (sac.pt, where the run trained one) on the run's validation tasks (the
region every choice is made on; `--split heldout` reads the test region, for reports only) at each temperature
(actions ~ softmax(logits / T) over legal actions; T = 0 is the argmax), with
the run's own baselines and the same humans' seed as the main job. This is the
measurement behind `PearlConfig.eval_temperature` (and, with the flags, `eval_prior_mean`
and `eval_posterior_mean`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from hhrc_suite.training.config import with_meta_test_settings
from hhrc_suite.training.experiment import load_tasks
from hhrc_suite.training.scores import meta_test_scores
from hhrc_suite.training.pearl import PearlTrainer


def scores_at(run: Path, checkpoint: str, temperatures, rollouts: int, posterior_mean: bool = False,
              prior_mean: bool = False, split: str = "validation") -> dict:
    tasks = load_tasks(run / "tasks.json")[split]
    baselines = json.loads((run / "baselines.json").read_text())[split]
    trainer = PearlTrainer.from_checkpoint(run / checkpoint, tasks[:1])
    out = {}
    for temperature in temperatures:
        trainer.cfg = with_meta_test_settings(trainer.cfg, dict(eval_temperature=float(temperature),
                                              eval_posterior_mean=posterior_mean, eval_prior_mean=prior_mean))
        s = meta_test_scores(trainer, tasks, baselines, rollouts)
        out[str(temperature)] = {"score": s["score"], "score_mean": s["score_mean"],
                                 "final_return": s["final_return"], "cumulative_return": float(np.sum(s["curve"])),
                                 "return_curve": s["curve"]}
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--temperatures", type=float, nargs="+", default=[1.0, 0.3, 0.1, 0.0])
    parser.add_argument("--rollouts", type=int, default=2, help="rollouts per context step (the main job's: 2)")
    parser.add_argument("--posterior-mean", action="store_true", help="act on the posterior mean of z")
    parser.add_argument("--prior-mean", action="store_true", help="first episode: act on z = 0, not a prior sample")
    parser.add_argument("--split", choices=["validation", "heldout"], default="validation",
                        help="tasks to score on (choose on validation; heldout is the test region)")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/eval_temperature.json"))
    args = parser.parse_args(argv)
    result: dict = {"split": args.split, "temperatures": args.temperatures, "posterior_mean": args.posterior_mean,
                    "prior_mean": args.prior_mean, "runs": {}}
    for run in args.runs:
        if not (run / "pearl.pt").exists():
            raise SystemExit(f"{run}: needs pearl.pt (a finished hhrc-train run folder)")
        ckpts = [c for c in ("pearl.pt", "sac.pt") if (run / c).exists()]
        result["runs"][str(run)] = {ckpt: scores_at(run, ckpt, args.temperatures, args.rollouts, args.posterior_mean,
                                                    args.prior_mean, args.split)
                                    for ckpt in ckpts}
    for ckpt in ("pearl.pt", "sac.pt"):
        result[ckpt] = {}
        for temperature in args.temperatures:
            runs = [r[ckpt][str(temperature)] for r in result["runs"].values() if ckpt in r]
            if not runs:
                continue
            s, cum = [r["score"] for r in runs], [r["cumulative_return"] for r in runs]
            agg = {"mean": float(np.mean(s)), "std": float(np.std(s, ddof=1)) if len(s) > 1 else 0.0, "per_run": s,
                   "cumulative_return_mean": float(np.mean(cum))}
            result[ckpt][str(temperature)] = agg
            print(f"{ckpt:9s} T={temperature:<4} {args.split} IQM score {agg['mean']:.3f} +- {agg['std']:.3f}  "
                  f"({', '.join(f'{x:.3f}' for x in s)}); cumulative return {agg['cumulative_return_mean']:.1f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1))
    return result


if __name__ == "__main__":
    main()
