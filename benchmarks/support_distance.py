"""The learner's score against h1's distance from the training support (issue 13: why validation and test differ).

    python benchmarks/support_distance.py --root ROOT [--tasks 40] [--sequences 8] [--rollouts 2]
        [--out benchmarks/results/support_distance.json] [--plot docs/support_distance.png]

`val_test_gap.py` reads the runs' own meta-tests; this script plays new episodes. Every structured-PEARL
checkpoint ROOT/default/seed*/pearl.pt is meta-tested the same way (``--sequences`` context sequences of
``--rollouts`` rollouts per context step, the humans' seeds of `evaluation.meta_test_sequences`) on five
groups of tasks, ordered by how far their h1 lies from what training showed:

- "train (trained on)": the first ``--tasks`` of the suite's training tasks, which every run trained on;
- "train region, unseen": as many fresh tasks of the training region (the suite's distribution, seed 4242);
- "validation": the runs' validation tasks (h1's |switch aversion| beyond training's band);
- "test": the runs' test tasks in meta-region "test" (|a| beyond validation's band too);
- "test-extrapolation": the runs' test tasks whose fatigue rate is beyond training's support.

Per task: the random-to-oracle score of the cumulative return (the sum of the episodes after 0..3 context
episodes; no context-free floor, so no floor's choice moves it) of the learner and of the Bayes-adaptive
reference (with its own group's prior, `headline_references.references`), and h1's switch aversion and
fatigue. Per group: IQM with 95% stratified bootstrap interval over seeds x tasks (rliable), the
learner's share of the reference's score, the headline's measure (the share of the cumulative gap from the
group's best context-free policy to the reference closed: IQM of per-task shares, and of the mean scores), both return curves after 0..3 context episodes, and the learner's
return after 3 context episodes minus after 1 (mean [95% CI]). The plot puts each task at its |a|.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from headline_references import references  # noqa: E402
from hhrc_suite.tasks import TaskDistribution
from hhrc_suite.tasks.scoring import normalized_scores
from hhrc_suite.training.aggregate import aggregate, gap_closed, gap_closed_of_means
from hhrc_suite.training.evaluation import meta_test_sequences
from hhrc_suite.training.experiment import ExperimentConfig, experiment_distribution, load_tasks, sample_tasks
from hhrc_suite.training.pearl import PearlTrainer

UNSEEN_TRAIN_SEED = 4242
GROUPS = ("train (trained on)", "train region, unseen", "validation", "test", "test-extrapolation")


def task_groups(cfg: ExperimentConfig, n: int, dist: TaskDistribution) -> dict[str, tuple[list, str]]:
    """{group: (tasks, the region whose prior the reference gets)}."""
    tasks = sample_tasks(cfg)
    unseen = dist.sample_many(np.random.default_rng(UNSEEN_TRAIN_SEED), n, "train")
    test = tasks["heldout"][:n]
    return {GROUPS[0]: (tasks["train"][:n], "train"), GROUPS[1]: (unseen, "train"),
            GROUPS[2]: (tasks["validation"][:n], "validation"),
            GROUPS[3]: ([s for s in test if dist.region(s.h1) == "test"], "test"),
            GROUPS[4]: ([s for s in test if dist.region(s.h1) == "test-extrapolation"], "test")}


def group_result(specs, prior_split: str, runs: list[Path], dist, sequences: int, rollouts: int) -> dict:
    ref = references(specs, prior_split, episodes=8, sequences=sequences, dist=dist)
    rand, orc = 4 * np.array(ref["random"]), 4 * np.array(ref["exact_oracle"])
    curves = np.array([meta_test_sequences(PearlTrainer.from_checkpoint(r / "pearl.pt", specs[:1]), specs,
                                           sequences, rollouts) for r in runs])  # (seeds, tasks, 4)
    learner, bayes_curves = curves.sum(axis=2), np.array(ref["bayes_adaptive"])
    bayes = bayes_curves.sum(axis=1)
    three_minus_one = aggregate(curves[:, :, 3] - curves[:, :, 1])  # in return: does the latent use episodes 2-3?
    s_learner, s_bayes = normalized_scores(learner, rand, orc), normalized_scores(bayes[None], rand, orc)
    agg_l, agg_b = aggregate(s_learner), aggregate(s_bayes)
    floor = 4 * np.array(ref["best_context_free"])  # the headline's measure, with this group's best context-free policy
    agg_gap = aggregate(gap_closed(learner, floor, bayes))
    return {"n_tasks": len(specs),
            "switch_aversion": [dist.switch_aversion(s.h1) for s in specs],
            "fatigue": [s.h1.fatigue for s in specs],
            "learner_score_per_task": np.nanmean(s_learner, axis=0).tolist(),
            "bayes_score_per_task": s_bayes[0].tolist(),
            "learner_score_iqm": agg_l["iqm"], "learner_score_iqm_ci": agg_l["iqm_ci"],
            "bayes_score_iqm": agg_b["iqm"], "bayes_score_iqm_ci": agg_b["iqm_ci"],
            "learner_share_of_bayes": agg_l["iqm"] / agg_b["iqm"],
            "best_context_free": ref["best_context_free_name"],
            "learner_gap_closed_iqm": agg_gap["iqm"], "learner_gap_closed_iqm_ci": agg_gap["iqm_ci"],
            "learner_gap_closed_of_score_means": gap_closed_of_means(s_learner, normalized_scores(floor, rand, orc),
                                                                     s_bayes[0]),
            "best_context_free_cumulative_return": float(floor.mean()),
            "gap_below_a_tenth_of_range": float(np.mean(np.abs(bayes - floor) < 0.1 * (orc - rand))),
            "learner_cumulative_return": float(learner.mean()), "bayes_cumulative_return": float(bayes.mean()),
            "learner_curve": curves.mean(axis=(0, 1)).tolist(), "bayes_curve": bayes_curves.mean(axis=0).tolist(),
            "learner_after_3_minus_after_1_mean": three_minus_one["mean"],
            "learner_after_3_minus_after_1_mean_ci": three_minus_one["mean_ci"]}


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    colors = dict(zip(GROUPS, ("#1b9e77", "#66a61e", "#7570b3", "#d95f02", "#e7298a")))
    for name, g in result["groups"].items():
        a = np.abs(g["switch_aversion"])
        ax.scatter(a, g["learner_score_per_task"], s=16, color=colors[name], label=f"{name}: PEARL")
        ax.scatter(a, g["bayes_score_per_task"], s=16, color=colors[name], marker="x", alpha=0.6)
        ax.hlines(g["learner_score_iqm"], a.min(), a.max(), color=colors[name], lw=2,  # the group's IQM
                  ls="--" if name == GROUPS[4] else "-")  # the fatigue extrapolation spans every |a|
    for band in result["bands"]:
        ax.axvline(band, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("h1's |switch aversion| (dotted: the train / validation / test bands)")
    ax.set_ylabel("cumulative return, random = 0, oracle = 1")
    ax.set_title("dots: structured PEARL (mean over seeds), bars: its IQM per group; crosses: Bayes-adaptive reference",
                 fontsize=9)
    ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", type=Path, required=True, help="folder with default/seed*/pearl.pt")
    parser.add_argument("--tasks", type=int, default=40, help="tasks per group (test: the runs' first N, split by region)")
    parser.add_argument("--sequences", type=int, default=8)
    parser.add_argument("--rollouts", type=int, default=2)
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/support_distance.json"))
    parser.add_argument("--plot", type=Path, default=None)
    args = parser.parse_args(argv)
    runs = sorted(p.parent for p in (args.root / "default").glob("seed*/pearl.pt"))
    if not runs:
        raise SystemExit(f"{args.root}/default/seed*/pearl.pt: no finished structured-PEARL run there")
    suites = {json.loads((r / "config.json").read_text()).get("suite") for r in runs}
    if len(suites) != 1:
        raise SystemExit(f"runs of several suites {sorted(map(str, suites))}: their tasks differ")
    cfg = ExperimentConfig(suite=suites.pop())
    if any(load_tasks(r / "tasks.json")["train"][0].to_json() != sample_tasks(cfg)["train"][0].to_json() for r in runs):
        raise SystemExit("a run's tasks are not its suite's (drawn without a suite?): this script needs a suite")
    dist = experiment_distribution(cfg)
    t0 = time.time()
    groups = task_groups(cfg, args.tasks, dist)
    result = {"runs": [str(r) for r in runs], "suite": cfg.suite, "sequences": args.sequences,
              "rollouts": args.rollouts, "bands": list(dist.bands), "fatigue_train_max": dist.fatigue_train_max,
              "groups": {name: group_result(specs, prior, runs, dist, args.sequences, args.rollouts)
                         for name, (specs, prior) in groups.items() if specs}}
    result["seconds"] = round(time.time() - t0, 1)
    summary = {n: {k: v for k, v in g.items() if not k.endswith("per_task") and k not in ("switch_aversion", "fatigue")}
               for n, g in result["groups"].items()}
    report({**result, "groups": summary})
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(result, indent=1, default=float) + "\n")
    if args.plot:
        plot(result, args.plot)
    return result


if __name__ == "__main__":
    main()
