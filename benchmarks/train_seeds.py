"""The headline results: `hhrc-train` on its default config over several seeds, aggregated.

    python benchmarks/train_seeds.py [--seeds 0 1 2] [--parallel 2] [--out benchmarks/results/seeds.json]

Runs one hhrc-train per seed through hhrc-sweep (`hhrc_suite.training.sweep`: Ray
tasks when the ray extra is installed, else one after another; a killed run is
retried with --resume, a finished one kept) in ROOT/base/seed<S>, with the sweep's
own aggregate and plots in ROOT, then prints mean and spread of the summary numbers and
checks them against issue #4's goals: held-out normalised score >= 0.9, PEARL
closes >= 2/3 of the gap between the non-adaptive SAC and the oracle, held-out
within 0.05 of training.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
import numpy as np

KEYS = ("heldout_normalized_score", "train_normalized_score", "gap_closed", "heldout_return", "train_return",
        "oracle_return", "non_adaptive_return", "non_adaptive_normalized_score", "random_return",
        "theoretical_max", "heuristic_return", "wall_time_s")


def run_seeds(seeds: list[int], root: Path, parallel: int, extra: list[str]) -> list[dict]:
    """The summary.json of one hhrc-train run per seed, run (or continued) as an hhrc-sweep in ``root``."""
    from hhrc_suite.training.experiment import ExperimentConfig
    from hhrc_suite.training.sweep import SweepSpec, run_sweep

    if len(extra) % 2 or any(flag != "--set" for flag in extra[::2]):
        raise SystemExit(f"train_seeds.py: only --set KEY=VALUE pairs go to hhrc-train, got {extra}")
    spec = SweepSpec(seeds=list(seeds), base=ExperimentConfig().with_overrides(extra[1::2]).to_dict())
    sweep = run_sweep(spec, root, num_cpus=parallel)
    runs = [Path(t["run_dir"]) for t in sweep["trials"].values()]
    missing = [str(r) for r in runs if not (r / "summary.json").exists()]
    if missing:
        raise SystemExit(f"train_seeds.py: {missing} did not finish (see {root / 'summary.json'})")
    return [json.loads((r / "summary.json").read_text()) for r in runs]


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--parallel", type=int, default=1,
                        help="runs at once: CPUs of the local Ray instance (each run uses one torch thread)")
    parser.add_argument("--root", type=Path, default=Path("runs/seeds"))
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/seeds.json"))
    parser.add_argument("extra", nargs="*", help="--set KEY=VALUE pairs for every hhrc-train run (after --)")
    args = parser.parse_args(argv)
    summaries = run_seeds(args.seeds, args.root, args.parallel, args.extra)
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
