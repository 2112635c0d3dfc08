"""Does anything beat the exact oracle? Every policy `humans_matter.py` runs, on `--tasks` sampled tasks.

    python benchmarks/oracle_mc_check.py [--tasks 100] [--episodes 40] [--sequences 4] [--split test] [--out FILE]

- The greedy oracle reads only the game's state: its expected return is computed exactly
  (`planner.policy_value`, expectimax over the Game's own branches) and compared with the exact
  oracle's value (`planner.expected_optimal_return`): no Monte-Carlo error at all.
- Every other policy (random, the context-free heuristics, the half-oracles, the Bayes-adaptive
  reference after 0..3 context episodes) is checked paired: the exact oracle's own policy plays the
  same episodes (the same humans' numbers, so the same order coins) and a policy beats it on a task
  where its mean return minus the oracle's exceeds 1.96 standard errors of that difference
  (`planner.beats_oracle`). An unpaired check (mean against the exact value, the returns' own
  standard error) once "confirmed" the greedy oracle above the exact one on task 133 of the test
  region, from 150 episodes that drew h2's other order 35 times instead of about 56 (returns -57 vs -350).
- Two stages: with ~10 policies on 100 tasks, a 97.5% one-sided test flags about one in 40 ties by
  chance. Every flag is rechecked on fresh episodes (`--recheck` times as many, other seeds: new
  humans' numbers and, for the Bayes-adaptive reference, new belief seeds); a policy counts as
  beating the oracle only where the recheck confirms it. Flags and rechecks are both reported.
Tasks: the default distribution's `--split`, seed 0 (the first `--tasks` of humans_matter's list).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from common import report  # noqa: E402
from humans_matter import belief_runs, mc  # noqa: E402
from hhrc_suite.tasks import RandomPolicy, TaskDistribution
from hhrc_suite.tasks.bayes import RULE, SAMPLES, BeliefPolicy
from hhrc_suite.tasks.planner import ExactOraclePolicy, beats_oracle, expected_optimal_return, policy_value
from hhrc_suite.tasks.policies import OraclePolicy, context_free_policies


RECHECK_SEED = 500_000  # fresh humans' numbers for the second stage


def paired_runs(spec, i, dist, split, episodes, sequences, rule, samples, base: int = 90_000, only=None):
    """{policy: (returns, the exact oracle's returns on the same episodes)} for every MC-checked policy
    (or those in `only`)."""
    s = base + i
    bseed = i + base - 90_000  # the first stage's belief seeds are the task index, as before
    want = (lambda name: True) if only is None else (lambda name: name in only)
    oracle = ExactOraclePolicy()
    same = mc(spec, oracle, episodes, s)
    out = {}
    simple = {"random": RandomPolicy(), **context_free_policies()}
    for name, policy in simple.items():
        if want(name):
            out[name] = (mc(spec, policy, episodes, s), same)
    for told in ("h1", "h2"):
        if want(f"half-oracle-{told}"):
            half = BeliefPolicy(dist, split, told=(told,), carry=False, seed=bseed, rule=rule, samples=samples)
            out[f"half-oracle-{told}"] = (belief_runs(spec, half, episodes, s), same)
    if any(want(f"bayes-adaptive-{k}") for k in range(4)):
        ba = BeliefPolicy(dist, split, seed=bseed, rule=rule, samples=samples)
        seeds = [s + 7919 * (j + 1) for j in range(sequences)]
        seqs = np.stack([belief_runs(spec, ba, 4, q) for q in seeds])
        seqs_oracle = np.stack([mc(spec, oracle, 4, q) for q in seeds])
        for k in range(4):
            if want(f"bayes-adaptive-{k}"):
                out[f"bayes-adaptive-{k}"] = (seqs[:, k], seqs_oracle[:, k])
    return out


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=int, default=100)
    parser.add_argument("--episodes", type=int, default=40, help="episodes per context-free policy and half-oracle")
    parser.add_argument("--sequences", type=int, default=4, help="4-episode Bayes-adaptive runs per task")
    parser.add_argument("--split", default="test", choices=["train", "validation", "test"])
    parser.add_argument("--rule", default=RULE, choices=["plan", "greedy"])
    parser.add_argument("--samples", type=int, default=SAMPLES)
    parser.add_argument("--recheck", type=int, default=20,
                        help="the second stage runs this many times the first's episodes/sequences on fresh seeds")
    parser.add_argument("--out", default=None)
    args = parser.parse_args(argv)
    dist = TaskDistribution.default()
    tasks = dist.sample_many(np.random.default_rng(0), args.tasks, args.split)
    greedy = OraclePolicy()
    worst: dict[str, float] = {}
    beaten: list[dict] = []
    flags: list[dict] = []
    t0 = time.time()
    for i, spec in enumerate(tasks):
        value = expected_optimal_return(spec)
        g = policy_value(spec, greedy.best_actions)
        worst["greedy-oracle (exact)"] = max(worst.get("greedy-oracle (exact)", -np.inf), g - value)
        if g > value + 1e-9:
            beaten.append({"policy": "greedy-oracle (exact)", "task": i, "value": g, "oracle": value})
        first = paired_runs(spec, i, dist, args.split, args.episodes, args.sequences, args.rule, args.samples)
        flagged = {}
        for name, (r, paired) in first.items():
            z, beats = beats_oracle(r, paired)
            worst[name] = max(worst.get(name, -np.inf), z)
            if beats:
                flagged[name] = {"policy": name, "task": i, "margin_in_se": round(z, 2),
                                 "estimate": float(value + (r - paired).mean()), "oracle": value}
        if flagged:
            again = paired_runs(spec, i, dist, args.split, args.recheck * args.episodes, args.recheck * args.sequences,
                                args.rule, args.samples, base=RECHECK_SEED, only=set(flagged))
            for name, (r, paired) in again.items():
                z, beats = beats_oracle(r, paired)
                flag = {**flagged[name], "recheck_n": len(r), "recheck_margin_in_se": round(z, 2),
                        "recheck_estimate": float(value + (r - paired).mean()), "confirmed": beats}
                flags.append(flag)
                if beats:
                    beaten.append(flag)
        print(f"task {i}: {time.time() - t0:.0f} s, flags {len(flags)}, confirmed {len(beaten)}", flush=True)
        out = summary(args, i + 1, time.time() - t0, beaten, worst, flags)
        if args.out and (i + 1) % 10 == 0:  # a partial result survives an interrupted run
            report(out, args.out)
    report(out, args.out)
    return out


def summary(args, checked, seconds, beaten, worst, flags) -> dict:
    worst = dict(worst)
    return {"split": args.split, "tasks": args.tasks, "tasks_checked": checked, "episodes": args.episodes,
            "bayes_sequences": args.sequences, "bayes_rule": args.rule, "bayes_samples": args.samples,
            "recheck_factor": args.recheck, "seconds": round(seconds, 1), "beaten": beaten, "flags": flags,
            "worst_margin": {"greedy-oracle (exact), return units": round(worst.pop("greedy-oracle (exact)"), 4),
                             **{f"{n}, paired se": round(v, 2) for n, v in worst.items()}}}


if __name__ == "__main__":
    main()
