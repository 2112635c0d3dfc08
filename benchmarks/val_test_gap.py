"""Where the headline's validation-test difference comes from (issue 13: "or the difference explained").

    python benchmarks/val_test_gap.py [--root runs/headline] [--refs benchmarks/results/headline_references.json]
        [--out benchmarks/results/val_test_gap.json] [--meta-test-file meta_test.json]

Reads the same runs and references as `headline.py` (no training, no new episodes; `--meta-test-file` as
there: another per-run file of meta_test.json's shape, e.g. meta_test_8.json) and recomputes the
share of the cumulative gap closed (IQM over seeds x tasks, 95% stratified bootstrap) on:

- each region with its own best context-free policy (the headline's definition);
- each region with ONE floor for both (each named context-free policy in turn), so that the floor's
  choice cannot move the figure;
- the test region split by h1's meta-region: "test" (beyond validation's switch aversion, inside
  training's fatigue rates) and "test-extrapolation" (fatigue beyond training's support).
Also the random-to-oracle score (no floor at all) on the same subsets, and (`--sequences N`, default 8)
the Bayes-adaptive reference given the TRAINING region's prior instead of the evaluated region's, on
the same tasks and seeds as `headline_references.py`: the ceiling for a learner that saw only training tasks.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from headline import check_suite, learner_matrix, load_runs  # noqa: E402
from headline_references import bayes_curve  # noqa: E402
from hhrc_suite.tasks.scoring import normalized_scores
from hhrc_suite.training.aggregate import aggregate, gap_closed
from hhrc_suite.training.experiment import ExperimentConfig, experiment_distribution, sample_tasks

SPLITS = {"test": "heldout", "validation": "validation"}
CONTEXT_FREE = ("heuristic-repeat", "heuristic-switch")


def subset_scores(R: np.ndarray, ref: dict, floor: np.ndarray, keep: np.ndarray) -> dict:
    """Cumulative gap closed and random-to-oracle score of (seeds, tasks, 4) returns on the tasks in `keep`."""
    cum = R[:, keep].sum(axis=2)
    bayes_cum = np.array(ref["bayes_adaptive"])[keep].sum(axis=1)
    rand, orc = np.array(ref["random"])[keep], np.array(ref["exact_oracle"])[keep]
    return {"n_tasks": int(keep.sum()),
            "gap_closed_cumulative_iqm": aggregate(gap_closed(cum, 4 * floor[keep], bayes_cum))["iqm"],
            "score_cumulative_iqm": aggregate(normalized_scores(cum, 4 * rand, 4 * orc))["iqm"],
            "bayes_score_cumulative_iqm": aggregate(normalized_scores(bayes_cum[None], 4 * rand, 4 * orc))["iqm"]}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", type=Path, default=Path("runs/headline"))
    parser.add_argument("--refs", type=Path, default=Path("benchmarks/results/headline_references.json"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/val_test_gap.json"))
    parser.add_argument("--sequences", type=int, default=8, help="Bayes-adaptive runs per task with the training prior")
    parser.add_argument("--meta-test-file", default="meta_test.json", help="per-run file of meta-test returns")
    args = parser.parse_args(argv)
    refs = json.loads(args.refs.read_text())
    cfg = ExperimentConfig(suite=refs["suite"])  # the references' tasks, whatever the default suite is now
    tasks = sample_tasks(cfg)
    dist = experiment_distribution(cfg)  # the prior of the suite's tasks (their regions)
    mt_file = args.meta_test_file
    default, paper = load_runs(args.root, "default", mt_file), load_runs(args.root, "paper", mt_file)
    check_suite(default + paper, refs)
    learners = {"structured PEARL": (default, "pearl"), "paper PEARL": (paper, "pearl"), "non-adaptive SAC": (default, "sac")}
    result = {"root": str(args.root), "regions": {}}
    if mt_file != "meta_test.json":
        result["meta_test_file"] = mt_file
    for split, key in SPLITS.items():
        ref = refs[split]
        specs = tasks[key]
        meta = [dist.region(s.h1) for s in specs]
        subsets = {"all": np.ones(len(specs), bool)}
        for name in sorted(set(meta)):
            subsets[name] = np.array([m == name for m in meta])
        floors = {"own best (" + ref["best_context_free_name"] + ")": np.array(ref["best_context_free"]),
                  **{n: np.array(ref[n]) for n in CONTEXT_FREE}}
        out = {}
        for lname, (runs, who) in learners.items():
            if not runs:
                continue
            R = learner_matrix(runs, key, who, mt_file)
            out[lname] = {f"floor {fname} / tasks {sname}": subset_scores(R, ref, floor, keep)
                          for fname, floor in floors.items() for sname, keep in subsets.items() if keep.any()}
        ba_train = np.array([bayes_curve(spec, dist, "train", args.sequences, 1000 + i) for i, spec in enumerate(specs)])
        result["regions"][split] = {"meta_region_counts": {n: int(k.sum()) for n, k in subsets.items()},
                                    "context_free_means": {n: float(np.mean(ref[n])) for n in CONTEXT_FREE},
                                    "bayes_adaptive_curve_own_prior": np.mean(ref["bayes_adaptive"], axis=0).tolist(),
                                    "bayes_adaptive_curve_training_prior": ba_train.mean(axis=0).tolist(),
                                    "learners": out}
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
