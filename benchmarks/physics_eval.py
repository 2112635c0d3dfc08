"""The same trained policy in the physics body and in the symbolic one, on the same held-out tasks.

    python benchmarks/physics_eval.py RUN [--n-tasks 6] [--temperature T] [--out benchmarks/results/physics_eval.json]

Runs `hhrc-eval RUN --backend symbolic` and `--backend physics` on the first
N held-out tasks of the run (the same seeds: the humans' draws are shared) and
reports the ratio of the returns after 3 context episodes. Goal (issue #4):
within 5%. Actions are sampled at the checkpoint's eval_temperature unless
`--temperature` is given; at T > 0 one task's longer episode in one body shifts the
shared action-sampling stream for every task after it, so the two bodies' rollouts
also differ by sampling noise. `--temperature 0` (argmax) leaves only the physics.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from hhrc_suite.training.evaluation import evaluate_checkpoint


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run", type=Path)
    parser.add_argument("--n-tasks", type=int, default=6)
    parser.add_argument("--temperature", type=float, default=None, help="meta-test action temperature")
    parser.add_argument("--out", type=Path, default=Path("benchmarks/results/physics_eval.json"))
    args = parser.parse_args(argv)
    settings = {} if args.temperature is None else {"eval_temperature": args.temperature}
    out = {}
    for backend in ("symbolic", "physics"):
        start = time.perf_counter()
        out[backend] = evaluate_checkpoint(args.run, backend, "heldout", args.n_tasks, rollouts=1,
                                           meta_test_settings=settings)
        out[backend]["wall_s"] = time.perf_counter() - start
    sym, phys = out["symbolic"]["final_return"], out["physics"]["final_return"]
    out["physics_over_symbolic_return"] = phys / sym if sym else float("nan")
    out["relative_difference"] = abs(phys - sym) / abs(sym) if sym else float("nan")
    out["within_5_percent"] = out["relative_difference"] <= 0.05
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(out, indent=1, default=float))
    print(json.dumps({k: v for k, v in out.items() if not isinstance(v, dict)}, indent=1))
    for backend in ("symbolic", "physics"):
        print(backend, "return after 0..3 context episodes:", [round(x, 2) for x in out[backend]["return_curve"]],
              f"({out[backend]['wall_s']:.0f} s)")
    return out


if __name__ == "__main__":
    main()
