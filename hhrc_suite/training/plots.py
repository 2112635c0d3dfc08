"""Figures of a run: the paper's Fig. 3 and the adaptation curve (matplotlib, no display)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_fig3(rows: list[dict], summary: dict, path: Path) -> None:
    """Training and held-out return against environment steps, baselines as lines."""
    pearl = [r for r in rows if r["phase"] == "pearl"]
    fig, ax = plt.subplots(figsize=(7, 4.2))
    if pearl:
        steps = [r["env_steps"] for r in pearl]
        ax.plot(steps, [r["train_return"] for r in pearl], "o-", label="PEARL, training tasks")
        ax.plot(steps, [r["heldout_return"] for r in pearl], "s-", label="PEARL, held-out tasks")
    for key, label, style in (
        ("theoretical_max", "theoretical maximum", "k--"),
        ("oracle_return", "oracle (told h1 and h2's order)", "g-."),
        ("non_adaptive_return", "non-adaptive SAC", "r:"),
        ("heuristic_return", "best heuristic", "m:"),
    ):
        if summary.get(key) is not None:
            ax.axhline(summary[key], linestyle=style[1:], color=style[0], label=label)
    ax.set_xlabel("environment steps (meta-training)")
    ax.set_ylabel("return after 3 context episodes")
    ax.set_title("Meta-test return (held-out baselines as lines)")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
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
