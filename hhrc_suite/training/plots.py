"""Figures of a run: the paper's Fig. 3 and the adaptation curve (matplotlib, no display)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hhrc_suite.training.experiment import best_heuristic  # noqa: E402
from hhrc_suite.training.scores import oracle_reference, oracle_reference_label  # noqa: E402


def _split_lines(summary: dict, baselines: dict, split: str) -> list[tuple[str, float, str, str]]:
    """(label, value, color, linestyle) of the baseline lines of one split of tasks."""
    b = baselines[split]
    best = best_heuristic(b)
    return [
        ("theoretical maximum", float(np.mean(b["theoretical_max"])), "k", "--"),
        (oracle_reference_label(b), float(np.mean(oracle_reference(b))), "g", "-."),
        (f"best heuristic ({best})", float(np.mean(b[best])), "m", ":"),
        ("non-adaptive SAC (end of training)",
         summary["non_adaptive_return" if split == "heldout" else "non_adaptive_train_return"], "r", ":"),
    ]


def plot_fig3(rows: list[dict], summary: dict, path: Path, baselines: dict) -> None:
    """Training- and held-out-task return against environment steps, each with its baselines as lines.

    ``baselines`` is the run's baselines.json ({"train": ..., "heldout": ...}).
    """
    pearl = [r for r in rows if r["phase"] == "pearl"]
    sac = [r for r in rows if r["phase"] == "sac"]  # evaluated on the same schedule since issue 13
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), sharey=True)
    for ax, split, title in ((axes[0], "train", "training tasks"), (axes[1], "heldout", "held-out tasks")):
        if pearl:
            ax.plot([r["env_steps"] for r in pearl], [r[f"{split}_return"] for r in pearl], "o-", color="C0",
                    label="PEARL")
        if len(sac) > 1:
            ax.plot([r["env_steps"] for r in sac], [r[f"{split}_return"] for r in sac], "s-", color="C3",
                    alpha=0.7, label="non-adaptive SAC")
        for label, value, color, style in _split_lines(summary, baselines, split):
            ax.axhline(value, color=color, linestyle=style, label=label)
        ax.set_title(f"meta-test on {title}")
        ax.set_xlabel("environment steps (meta-training)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("return after 3 context episodes")
    handles, labels = axes[1].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_adaptation(summary: dict, path: Path) -> None:
    """Return after 0, 1, 2, 3 context episodes on training and held-out tasks."""
    adaptation = summary["adaptation"]
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for split, marker in (("train", "o"), ("heldout", "s")):
        curve = adaptation.get(f"{split}_return")
        if curve:
            ax.plot(range(len(curve)), curve, marker + "-", label=f"PEARL, {split} tasks")
    for key, label, color in (("oracle_return", "oracle", "g"), ("non_adaptive_return", "non-adaptive SAC", "r"),
                              ("random_return", "random", "gray")):
        if summary.get(key) is not None:
            ax.axhline(summary[key], color=color, linestyle="--", label=f"{label} (held-out)")
    ax.set_xticks(range(4))
    ax.set_xlabel("context episodes collected on the task")
    ax.set_ylabel("return")
    ax.set_title("Adaptation")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
