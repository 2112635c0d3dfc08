"""Second look at every (policy, task) that `humans_matter.py` flagged as beating the exact oracle.

    python benchmarks/oracle_mc_check.py [--results benchmarks/results/humans_matter.json] [--episodes 300]

Returns are heavy-tailed (a bad run of mis-passes can cost 100+), so 8 episodes can show a
standard error near zero; each flagged pair is rerun with `--episodes` fresh episodes and counts as
beating the oracle only if it still exceeds the oracle's exact value by more than 1.96 standard errors.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from common import report  # noqa: E402
from humans_matter import belief_runs, mc  # noqa: E402
from hhrc_suite.tasks import RandomPolicy, TaskDistribution
from hhrc_suite.tasks.bayes import BeliefPolicy
from hhrc_suite.tasks.policies import OraclePolicy, context_free_policies


def runs(name, spec, dist, i, episodes, seed):
    if name.startswith("half-oracle-"):
        return belief_runs(spec, BeliefPolicy(dist, "test", told=(name.split("-")[-1],), carry=False, seed=i), episodes, seed)
    if name.startswith("bayes-adaptive-"):
        k = int(name.split("-")[-1])  # the (k+1)-th episode of fresh 4-episode sequences
        ba = BeliefPolicy(dist, "test", seed=i)
        return np.array([belief_runs(spec, ba, k + 1, seed + 7919 * j)[k] for j in range(episodes)])
    policy = {"random": RandomPolicy(), "greedy-oracle": OraclePolicy(), **context_free_policies()}[name]
    return mc(spec, policy, episodes, seed)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--results", default="benchmarks/results/humans_matter.json")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--top", type=int, default=0, help="only the K largest margins per policy (0: all)")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    data = json.loads(open(args.results).read())
    per = data["per_task"]
    oracle = np.array(per["oracle"])
    dist = TaskDistribution.default()
    tasks = dist.sample_many(np.random.default_rng(0), len(oracle), data["split"])
    flagged = []
    for n in per:
        if n == "oracle":
            continue
        margin = np.array(per[n]) - oracle
        over = [int(i) for i in np.argsort(-margin) if margin[i] > 1e-9]
        flagged += [(n, i) for i in (over[: args.top] if args.top else over)]
    out = {"episodes": args.episodes, "checked": 0, "confirmed": [], "worst_margin_in_se": None}
    worst = -np.inf
    for name, i in flagged:
        r = runs(name, tasks[i], dist, int(i), args.episodes, 90_000 + int(i))
        z = (r.mean() - oracle[i]) / (r.std(ddof=1) / np.sqrt(len(r)) + 1e-12)
        worst = max(worst, z)
        out["checked"] += 1
        print(f"{name} task {i}: mean {r.mean():.3f} oracle {oracle[i]:.3f} z {z:.2f}", flush=True)
        if z > 1.96:
            out["confirmed"].append({"policy": name, "task": int(i), "mean": float(r.mean()), "oracle": float(oracle[i])})
    out["worst_margin_in_se"] = round(float(worst), 2)
    report(out, args.out)
    return out


if __name__ == "__main__":
    main()
