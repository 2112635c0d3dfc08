"""The headline results: `hhrc-train` on its default config over several seeds, aggregated.

    python benchmarks/train_seeds.py [--seeds 0 1 2] [--parallel 2] [--out benchmarks/results/seeds.json]

Runs one `hhrc-train --seed S --out runs/seeds/seedS` per seed (resuming a run
that is already there), then prints mean and spread of the summary numbers and
checks them against issue #4's goals: held-out normalised score >= 0.9, PEARL
closes >= 2/3 of the gap between the non-adaptive SAC and the oracle, held-out
within 0.05 of training.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
import numpy as np

KEYS = ("heldout_normalized_score", "train_normalized_score", "gap_closed", "heldout_return", "train_return",
        "oracle_return", "non_adaptive_return", "non_adaptive_normalized_score", "random_return",
        "theoretical_max", "heuristic_return", "wall_time_s")


def run_seed(seed: int, root: Path, extra: list[str]) -> dict:
    run = root / f"seed{seed}"
    if (run / "summary.json").exists():
        return json.loads((run / "summary.json").read_text())
    cmd = [sys.executable, "-m", "hhrc_suite.training.cli", "--seed", str(seed), "--out", str(run), "--no-progress"]
    if (run / "state.json").exists():
        cmd = [sys.executable, "-m", "hhrc_suite.training.cli", "--resume", str(run), "--no-progress"]
    subprocess.run(cmd + extra, check=True)
    return json.loads((run / "summary.json").read_text())


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--parallel", type=int, default=1, help="runs at once (each uses one torch thread)")
    parser.add_argument("--root", type=Path, default=Path("runs/seeds"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/seeds.json"))
    parser.add_argument("extra", nargs="*", help="arguments passed to hhrc-train (after --)")
    args = parser.parse_args(argv)
    with ThreadPoolExecutor(args.parallel) as pool:
        summaries = list(pool.map(lambda s: run_seed(s, args.root, args.extra), args.seeds))
    agg = {}
    for key in KEYS:
        values = np.array([s[key] for s in summaries], dtype=float)
        agg[key] = {"mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                    "values": values.tolist()}
    gap = agg["train_normalized_score"]["mean"] - agg["heldout_normalized_score"]["mean"]
    result = {
        "seeds": args.seeds,
        "machine": summaries[0]["machine"],
        "parallel_runs": args.parallel,
        "summary": agg,
        "adaptation_heldout_score": np.mean([s["adaptation"]["heldout_score"] for s in summaries], axis=0).tolist(),
        "adaptation_heldout_return": np.mean([s["adaptation"]["heldout_return"] for s in summaries], axis=0).tolist(),
        "goals": {
            "heldout_normalized_score >= 0.9": agg["heldout_normalized_score"]["mean"] >= 0.9,
            "gap_closed >= 2/3": agg["gap_closed"]["mean"] >= 2 / 3,
            "|train - heldout score| <= 0.05": abs(gap) <= 0.05,
        },
    }
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
