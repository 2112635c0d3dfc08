"""The headline: PEARL variants and the non-adaptive SAC over seeds, against the exact references.

    python benchmarks/headline.py [--root runs/headline] [--variants default paper]
        [--refs benchmarks/results/headline_references.json] [--out benchmarks/results/headline.json]
        [--meta-test-file meta_test.json] [--docs docs]

Reads ROOT/<variant>/seed<S>/meta_test.json (per task, returns after 0..3 context episodes) of every
finished run and the references of `headline_references.py` (same fixed validation and test tasks
for every seed; `--meta-test-file` names another file of that shape in each run folder, e.g. the
8-sequence rescore `python -m hhrc_suite.training.evaluation RUN... --sequences 8 --out meta_test_8.json`). Per split, per learner, aggregated with rliable over the (seeds x tasks) matrix
(IQM and mean with 95% stratified bootstrap intervals, bottom quartile):

- ``score_final`` / ``score_cumulative``: normalised per task from random (0) to the exact oracle (1);
  cumulative = the sum of the four meta-test episodes (after 0, 1, 2, 3 context episodes).
- ``gap_closed_final`` / ``gap_closed_cumulative`` (the headline): per task, the share of the gap from
  the best context-free policy to the Bayes-adaptive reference closed (its cumulative return is the
  sum of its own four episodes). Tasks whose reference is not above the floor are left out of it (since
  2026-12-25; ``gap_closed_cumulative_signed``: the old definition, which kept them and credited a learner
  below both with more than the gap there). ``*_of_score_means``: the share of the gap that the mean
  random-to-oracle score closes, every task counted (`aggregate.gap_closed_of_means`, bootstrap over
  tasks); ``*_of_means``: the same share of the mean returns over all runs and tasks.
- ``cumulative_return_minus_best_context_free``: the learner's cumulative return minus the best context-free
  policy's, per seed and task, aggregated (mean and IQM with intervals).
- ``return_curve``: mean return after 0..3 context episodes, and after 3 minus after 1
  (``return_3_minus_1_paired``: the per seed and task difference aggregated, mean with its 95% interval).
It also writes docs/fig3_headline.png (returns against environment steps, mean and 95% band over
seeds, each split's references as lines) and docs/adaptation_headline.png.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.training.aggregate import aggregate, gap_closed, gap_closed_of_means
from hhrc_suite.tasks.scoring import normalized_scores

SPLITS = {"test": "heldout", "validation": "validation"}  # references' name -> meta_test.json's name


def load_runs(root: Path, variant: str, name: str = "meta_test.json") -> list[Path]:
    return sorted(p.parent for p in (root / variant).glob(f"seed*/{name}"))


def check_suite(runs: list[Path], refs: dict) -> None:
    """Refuse runs trained on another suite than the references' (their tasks would not be the same)."""
    for run in runs:
        suite = json.loads((run / "config.json").read_text()).get("suite")
        if suite != refs.get("suite"):
            raise SystemExit(f"{run}: trained on suite {suite!r}, the references are of {refs.get('suite')!r} "
                             "(python benchmarks/headline_references.py writes them for the default suite)")


def learner_matrix(runs: list[Path], split: str, learner: str, name: str = "meta_test.json") -> np.ndarray:
    """(seeds, tasks, 4) returns."""
    return np.array([json.loads((r / name).read_text())[split][learner] for r in runs])


def scores(R: np.ndarray, ref: dict) -> dict:
    rand, orc = np.array(ref["random"]), np.array(ref["exact_oracle"])
    cf, bayes = np.array(ref["best_context_free"]), np.array(ref["bayes_adaptive"])
    cum, bayes_cum = R.sum(axis=2), bayes.sum(axis=1)
    out = {
        "score_final": aggregate(normalized_scores(R[:, :, -1], rand, orc)),
        "score_cumulative": aggregate(normalized_scores(cum, 4 * rand, 4 * orc)),
        "gap_closed_final": aggregate(gap_closed(R[:, :, -1], cf, bayes[:, -1])),
        "gap_closed_cumulative": aggregate(gap_closed(cum, 4 * cf, bayes_cum)),
        "gap_closed_cumulative_signed": aggregate(gap_closed(cum, 4 * cf, bayes_cum, signed=True)),
        "gap_closed_final_of_score_means": gap_closed_of_means(*(normalized_scores(x, rand, orc) for x in
                                                               (R[:, :, -1], cf, bayes[:, -1]))),
        "gap_closed_cumulative_of_score_means": gap_closed_of_means(*(normalized_scores(x, 4 * rand, 4 * orc) for x in
                                                                    (cum, 4 * cf, bayes_cum))),
        "gap_closed_cumulative_of_means": float((cum.mean() - 4 * cf.mean()) / (bayes_cum.mean() - 4 * cf.mean())),
        "gap_closed_final_of_means": float((R[:, :, -1].mean() - cf.mean()) / (bayes[:, -1].mean() - cf.mean())),
        "return_curve": R.mean(axis=(0, 1)).tolist(),
        "cumulative_return": float(cum.mean()),
        "cumulative_return_per_seed": cum.mean(axis=1).tolist(),
        # per seed and task, the learner's cumulative return minus the best context-free policy's (in return)
        "cumulative_return_minus_best_context_free": aggregate(cum - 4 * cf[None]),
    }
    out["return_3_minus_1"] = out["return_curve"][3] - out["return_curve"][1]
    out["return_3_minus_1_paired"] = aggregate(R[:, :, 3] - R[:, :, 1])
    return out


def reference_summary(ref: dict) -> dict:
    bayes = np.array(ref["bayes_adaptive"])
    return {"exact_oracle": float(np.mean(ref["exact_oracle"])), "random": float(np.mean(ref["random"])),
            "best_context_free": float(np.mean(ref["best_context_free"])),
            "best_context_free_name": ref["best_context_free_name"],
            "bayes_adaptive_curve": bayes.mean(axis=0).tolist(), "bayes_adaptive_cumulative": float(bayes.sum(axis=1).mean()),
            "bayes_adaptive_score_cumulative": aggregate(normalized_scores(
                bayes.sum(axis=1), 4 * np.array(ref["random"]), 4 * np.array(ref["exact_oracle"])))}


def metric_rows(runs: list[Path], phase: str) -> list[list[dict]]:
    return [[r for r in csv.DictReader((run / "metrics.csv").open()) if r["phase"] == phase] for run in runs]


def plot_fig3(by_variant: dict, refs: dict, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (("train_return", "training tasks", None), ("validation_return", "validation", "validation"),
              ("heldout_return", "test", "test"))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharey=True)
    for ax, (key, title, split) in zip(axes, panels):
        for (label, runs, phase), color in zip(by_variant.values(), ("C0", "C1", "C2", "C3")):
            rows = metric_rows(runs, phase)
            n = min(len(r) for r in rows)
            x = np.mean([[float(r["env_steps"]) for r in rr[:n]] for rr in rows], axis=0)
            y = np.array([[float(r[key]) for r in rr[:n]] for rr in rows])
            m, half = y.mean(axis=0), 1.96 * y.std(axis=0, ddof=1) / np.sqrt(len(y)) if len(y) > 1 else 0 * y[0]
            ax.plot(x, m, color=color, label=f"{label} ({len(y)} seeds)")
            ax.fill_between(x, m - half, m + half, color=color, alpha=0.2)
        if split is not None:
            s = reference_summary(refs[split])
            for name, val, style in (("exact oracle", s["exact_oracle"], "k-"),
                                     ("Bayes-adaptive, 3 context eps.", s["bayes_adaptive_curve"][3], "m--"),
                                     (f"best context-free ({s['best_context_free_name']})", s["best_context_free"], "g:"),
                                     ("random", s["random"], "r:")):
                ax.axhline(val, linestyle=style[1:], color=style[0], label=name, linewidth=1)
        ax.set_title(f"{title}: return after 3 context episodes")
        ax.set_xlabel("environment steps (PEARL)")
        ax.legend(fontsize=7)
    axes[0].set_ylabel("mean return (band: 95% CI over seeds)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def plot_adaptation(result: dict, out: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4.2))
    test = result["test"]
    for name, s in test["learners"].items():
        ax.plot(range(4), s["return_curve"], marker="o", label=name)
    ref = test["references"]
    ax.plot(range(4), ref["bayes_adaptive_curve"], "m--", marker="s", label="Bayes-adaptive reference")
    ax.axhline(ref["exact_oracle"], color="k", linewidth=1, label="exact oracle")
    ax.axhline(ref["best_context_free"], color="g", linestyle=":", label="best context-free")
    ax.set_xticks(range(4))
    ax.set_xlabel("context episodes before this one")
    ax.set_ylabel("mean return, test tasks")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--root", type=Path, default=Path("runs/headline"))
    parser.add_argument("--refs", type=Path, default=Path("benchmarks/results/headline_references.json"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/headline.json"))
    parser.add_argument("--docs", type=Path, default=Path("docs"), help="folder of the two plots")
    parser.add_argument("--meta-test-file", default="meta_test.json",
                        help="per-run file of meta-test returns (e.g. meta_test_8.json from an 8-sequence rescore)")
    args = parser.parse_args(argv)
    refs = json.loads(args.refs.read_text())
    name = args.meta_test_file
    default, paper = load_runs(args.root, "default", name), load_runs(args.root, "paper", name)
    # paper runs train no SAC of their own (headline_runs.sh: sac_iterations=0): one non-adaptive SAC, the default's
    learners = {"structured PEARL (default)": (default, "pearl"), "paper PEARL": (paper, "pearl"),
                "non-adaptive SAC": (default, "sac")}
    learners = {k: v for k, v in learners.items() if v[0]}
    check_suite(default + paper, refs)
    result = {"suite": refs.get("suite"), "seeds": {"default": [r.name for r in default], "paper": [r.name for r in paper]}}
    if name != "meta_test.json":
        result["meta_test_file"] = name
    for split, key in SPLITS.items():
        result[split] = {"references": reference_summary(refs[split]),
                         "learners": {n: scores(learner_matrix(runs, key, who, name), refs[split])
                                      for n, (runs, who) in learners.items()}}
    best = max((n for n in learners if "PEARL" in n),
               key=lambda n: result["validation"]["learners"][n]["gap_closed_cumulative"]["iqm"])
    t, v = result["test"]["learners"][best], result["validation"]["learners"][best]
    result["headline"] = {
        "best_pearl_by_validation": best,
        "test_gap_closed_cumulative": t["gap_closed_cumulative"],
        "validation_gap_closed_cumulative": v["gap_closed_cumulative"],
        "test_gap_closed_cumulative_of_score_means": t["gap_closed_cumulative_of_score_means"],
        "validation_gap_closed_cumulative_of_score_means": v["gap_closed_cumulative_of_score_means"],
        "validation_minus_test_gap_closed_cumulative_iqm": v["gap_closed_cumulative"]["iqm"] - t["gap_closed_cumulative"]["iqm"],
        "test_return_after_1_and_3_context_episodes": [t["return_curve"][1], t["return_curve"][3]],
        "goals": {"gap_closed_cumulative IQM >= 2/3": t["gap_closed_cumulative"]["iqm"] >= 2 / 3,
                  "return after 3 > after 1": t["return_curve"][3] > t["return_curve"][1],
                  "|validation - test| <= 0.05": abs(v["gap_closed_cumulative"]["iqm"]
                                                     - t["gap_closed_cumulative"]["iqm"]) <= 0.05},
    }
    bench = Path("benchmarks/results/bench_grad_step.json")
    if bench.exists():
        grad_step = json.loads(bench.read_text())
        result["flop_rate_ratio"] = grad_step.get("ratio")
        result["flop_rate_ratio_cpu"] = grad_step.get("ratio_cpu")  # thread CPU time: preemption left out
    report(result, args.out)
    plot_fig3({"structured PEARL": ("structured PEARL", default, "pearl"), "paper PEARL": ("paper PEARL", paper, "pearl"),
               "SAC": ("non-adaptive SAC", default, "sac")} if paper else
              {"structured PEARL": ("structured PEARL", default, "pearl"), "SAC": ("non-adaptive SAC", default, "sac")},
              refs, args.docs / "fig3_headline.png")
    plot_adaptation(result, args.docs / "adaptation_headline.png")
    return result


if __name__ == "__main__":
    main()
