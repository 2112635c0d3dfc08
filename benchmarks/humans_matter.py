"""Do both humans matter, and does more context help? The issue-12 numbers on the test region.

    python benchmarks/humans_matter.py [--tasks 200] [--episodes 10] [--split test] [--out FILE]
                                       [--distribution hidden-aversion] [--set '{"min_subgoals": 4}']

Per task (the default distribution's `split`, seed 0): the exact oracle's expected return (exact,
from `planner.expected_optimal_return`: the 1.0), the random policy (the 0.0), every context-free
heuristic (`context_free_policies`: repeat/switch x wait never/every 2, 3, 4 handovers), the
greedy oracle, the half-oracles told only h1's parameters / only h2's traits (`BeliefPolicy`,
no memory across episodes), the same rule told nothing and without memory on the same episodes ("told-nothing":
half-oracle-h1 minus it is what being told h1 adds over learning it within the episode), the same rule with h1
held at its prior ("h1-from-prior": half-oracle-h1 minus it is what h1's parameters are worth to the rule, not the
part of the half-oracle's share that is h2 learned within the episode)
and the Bayes-adaptive reference after 0, 1, 2, 3 context episodes
(the same `BeliefPolicy` learning across 4 episodes; `--sequences` runs of them per task).
`--set` replaces fields of the default distribution, or of `--distribution NAME` (`TaskDistribution.named`):
a candidate; measure candidates on validation only.
The figures are also given "paired": each policy's mean as the exact oracle's value plus its mean difference
from the oracle on the same episodes (the same expectation without the order coin's variance), with 95% intervals
from a bootstrap over tasks of those per-task paired estimates ("paired" / "intervals_95"; the best context-free
policy held at the one chosen on all tasks).
Gaps are means over tasks: gap = oracle - best context-free (best by mean return over the tasks).
Every Monte-Carlo mean is also checked against the exact oracle, paired: the exact oracle's own
policy plays the same episodes (the same humans' numbers, so the same order coins), and a policy
"beats" it on a task when its mean return minus the oracle's on those episodes exceeds 1.96 standard
errors of that difference (`planner.beats_oracle`; an unpaired check is fooled by the order coin).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import numpy as np

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.tasks import RandomPolicy, TaskDistribution
from hhrc_suite.tasks.bayes import RULE, SAMPLES, BeliefPolicy, play_with_belief
from hhrc_suite.tasks.episode import play
from hhrc_suite.tasks.planner import ExactOraclePolicy, Rules, beats_oracle, order_prior, t975
from hhrc_suite.tasks.policies import OraclePolicy, context_free_policies
from hhrc_suite.tasks.rng import make_rngs


def distribution_from_json(text: str, base: str | None = None) -> TaskDistribution:
    """The default (or `TaskDistribution.named(base)`) with the fields of a JSON object replaced (lists become tuples)."""
    tuples = lambda v: tuple(tuples(x) for x in v) if isinstance(v, list) else v  # noqa: E731
    start = TaskDistribution.named(base) if base else TaskDistribution.default()
    return dataclasses.replace(start, **{k: tuples(v) for k, v in json.loads(text).items()})


def mc(spec, policy, episodes: int, seed: int) -> np.ndarray:
    rngs = make_rngs(seed)
    return np.array([play(spec, policy, rngs.humans, rngs.layout) for _ in range(episodes)])


def belief_runs(spec, policy: BeliefPolicy, episodes: int, seed: int) -> np.ndarray:
    """(runs, episodes) returns; the belief is reset per run (a new task) and carried within it."""
    rngs = make_rngs(seed)
    policy.set_task(spec)
    return np.array([play_with_belief(spec, policy, rngs.humans, rngs.layout) for _ in range(episodes)])


class H1FromPrior(BeliefPolicy):
    """Told nothing, no memory; h1 stays at its prior (never updated), h2 filtered within the episode as the
    half-oracles do: half-oracle-h1 minus it is what h1's parameters are worth to the rule, without the
    part of the h1 half-oracle's share that is h2 learned within the episode."""

    def observe(self, game_before, action, event):
        super().observe(game_before, action, event)
        self.h1_logw = np.zeros(len(self.profiles))


def task_runs(spec, i: int, dist, split: str, episodes: int, sequences: int, rule: str, samples: int):
    """{policy: returns} and {policy: the exact oracle's returns on the same humans' numbers} on one task."""
    s = 1000 + i  # the same humans' seed for every policy on a task: common random numbers
    oracle = ExactOraclePolicy()
    runs = {"random": mc(spec, RandomPolicy(), episodes, s), "greedy-oracle": mc(spec, OraclePolicy(), episodes, s)}
    for name, policy in context_free_policies().items():
        runs[name] = mc(spec, policy, episodes, s)
    for told in ("h1", "h2"):
        half = BeliefPolicy(dist, split, told=(told,), carry=False, seed=i, rule=rule, samples=samples)
        runs[f"half-oracle-{told}"] = belief_runs(spec, half, episodes, s)
    # told nothing, no memory, on the same episodes: what the half-oracles' rule learns within an episode alone,
    # so that half-oracle-h1 minus it is what h1's parameters themselves are worth
    blind = BeliefPolicy(dist, split, carry=False, seed=i, rule=rule, samples=samples)
    runs["told-nothing"] = belief_runs(spec, blind, episodes, s)
    runs["h1-from-prior"] = belief_runs(spec, H1FromPrior(dist, split, carry=False, seed=i, rule=rule, samples=samples),
                                        episodes, s)
    same = mc(spec, oracle, episodes, s)
    paired = {n: same for n in runs}
    ba = BeliefPolicy(dist, split, seed=i, rule=rule, samples=samples)
    seeds = [s + 7919 * (j + 1) for j in range(sequences)]
    seqs = np.stack([belief_runs(spec, ba, 4, q) for q in seeds])
    seqs_oracle = np.stack([mc(spec, oracle, 4, q) for q in seeds])
    for k in range(4):
        runs[f"bayes-adaptive-{k}"], paired[f"bayes-adaptive-{k}"] = seqs[:, k], seqs_oracle[:, k]
    value = sum(w * oracle.planner(spec, spec.h1, order).value(Rules(spec, spec.h1, order).start())
                for w, order in order_prior(spec))
    return runs, paired, value


def measure(n_tasks: int, episodes: int, split: str, sequences: int, seed: int = 0, out=None, rule: str = RULE,
            samples: int = SAMPLES, dist: TaskDistribution | None = None) -> dict:
    dist = dist or TaskDistribution.default()
    tasks = dist.sample_many(np.random.default_rng(seed), n_tasks, split)
    cf = context_free_policies()
    names = ["random", *cf, "greedy-oracle", "half-oracle-h1", "half-oracle-h2", "told-nothing", "h1-from-prior",
             *[f"bayes-adaptive-{k}" for k in range(4)]]
    ret = {n: np.zeros(n_tasks) for n in names}
    z = {n: np.zeros(n_tasks) for n in names}  # margin over the exact oracle, in paired standard errors
    # value + mean(returns - the oracle's on the same episodes): the same expectation, without h2's order coin's variance
    cv = {n: np.zeros(n_tasks) for n in names}
    oracle = np.zeros(n_tasks)
    t0 = time.time()
    for i, spec in enumerate(tasks):
        runs, paired, oracle[i] = task_runs(spec, i, dist, split, episodes, sequences, rule, samples)
        for name, r in runs.items():
            ret[name][i], z[name][i] = r.mean(), beats_oracle(r, paired[name])[0]
            cv[name][i] = oracle[i] + float(np.mean(r - paired[name]))
        if (i + 1) % 20 == 0 and out:  # a partial result survives an interrupted run
            part = [{n: v[: i + 1] for n, v in d.items()} for d in (ret, z, cv)]
            report(summarise(tasks[: i + 1], *part[:2], oracle[: i + 1], cf, episodes, sequences, time.time() - t0,
                             rule, samples, part[2]), out, leave_out=("per_task", "mean_return"))
    return summarise(tasks, ret, z, oracle, cf, episodes, sequences, time.time() - t0, rule, samples, cv)


def figures(mean: dict, O: float, cf) -> dict:
    """The three must-show figures from mean returns (`mean`) and the exact oracle's mean value `O`."""
    best_cf = max(cf, key=lambda n: mean[n])
    R, B = mean["random"], mean[best_cf]
    gap = O - B
    closed = lambda n: (mean[n] - B) / gap  # noqa: E731
    return {
        "best_context_free": best_cf,
        "best_context_free_loss_of_random_to_oracle_range": round((O - B) / (O - R), 3),
        "gap_best_context_free_to_oracle": round(gap, 3),
        "gap_closed": {n: round(closed(n), 3) for n in ("half-oracle-h1", "half-oracle-h2", "told-nothing",
                                                         "h1-from-prior", "greedy-oracle",
                                                         *[f"bayes-adaptive-{k}" for k in range(4)])},
        "bayes_adaptive_3_minus_1_share_of_gap": round((mean["bayes-adaptive-3"] - mean["bayes-adaptive-1"]) / gap, 3),
    }


def summarise(tasks, ret, z, oracle, cf, episodes, sequences, seconds, rule, samples, cv=None) -> dict:
    mean = {n: float(v.mean()) for n, v in ret.items()}
    O = float(oracle.mean())
    runs = lambda n: sequences if n.startswith("bayes-adaptive-") else episodes  # noqa: E731
    beats = {n: int(np.sum(z[n] > t975(runs(n) - 1))) for n in ret}  # as planner.beats_oracle decides
    out = {
        "split": tasks[0].meta.get("split"), "tasks": len(tasks), "episodes_per_task": episodes,
        "bayes_sequences_per_task": sequences, "bayes_rule": rule, "bayes_samples": samples,
        "seconds": round(seconds, 1),
        "regions": {r: sum(t.meta.get("region") == r for t in tasks) for r in ("test", "test-extrapolation")},
        "mean_return": {"exact-oracle": round(O, 3), **{n: round(v, 3) for n, v in mean.items()}},
        **figures(mean, O, cf),
    }
    if cv is not None:  # the same figures from the paired estimates (oracle value + mean paired difference)
        cv_mean = {n: float(v.mean()) for n, v in cv.items()}
        out["paired"] = {"mean_return": {n: round(v, 3) for n, v in cv_mean.items()}, **figures(cv_mean, O, cf)}
        out["paired"]["intervals_95"] = bootstrap_intervals(cv, oracle, out["paired"]["best_context_free"])
    return {
        **out,
        "tasks_where_a_policy_beats_the_exact_oracle_beyond_95pct_mc_error": beats,
        "largest_margin_over_the_exact_oracle_in_paired_se": {n: round(float(v.max()), 2) for n, v in z.items()},
        "per_task": {"oracle": oracle.round(4).tolist(), **{n: v.round(4).tolist() for n, v in ret.items()},
                     **({} if cv is None else {"paired": {n: v.round(4).tolist() for n, v in cv.items()}})},
    }


def bootstrap_intervals(cv: dict, oracle: np.ndarray, best_cf: str, draws: int = 4000, seed: int = 0) -> dict:
    """95% percentile intervals of the must-show figures from the paired per-task estimates, resampling tasks
    (each task's estimate carries its own Monte-Carlo noise, so this covers both the tasks drawn and the episodes
    played). The best context-free policy stays the one chosen on all tasks."""
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(oracle), size=(draws, len(oracle)))
    m = {n: v[idx].mean(1) for n, v in cv.items()}
    O, B, R = oracle[idx].mean(1), m[best_cf], m["random"]
    gap = O - B
    stats = {"best_context_free_loss_of_random_to_oracle_range": gap / (O - R),
             "half-oracle-h1": (m["half-oracle-h1"] - B) / gap, "half-oracle-h2": (m["half-oracle-h2"] - B) / gap,
             "half-oracle-h1_minus_told-nothing": (m["half-oracle-h1"] - m["told-nothing"]) / gap,
             "half-oracle-h1_minus_h1-from-prior": (m["half-oracle-h1"] - m["h1-from-prior"]) / gap,
             "bayes_adaptive_3_minus_1_share_of_gap": (m["bayes-adaptive-3"] - m["bayes-adaptive-1"]) / gap}
    return {k: [round(float(np.percentile(v, 2.5)), 3), round(float(np.percentile(v, 97.5)), 3)]
            for k, v in stats.items()}


def pool(paths) -> dict:
    """The paired figures and their intervals over the tasks of several result files (other task seeds) together."""
    runs = [json.load(open(p)) for p in paths]
    names = [n for n in runs[0]["per_task"]["paired"] if all(n in r["per_task"]["paired"] for r in runs)]
    cv = {n: np.concatenate([r["per_task"]["paired"][n] for r in runs]) for n in names}
    oracle = np.concatenate([r["per_task"]["oracle"] for r in runs])
    cf = [n for n in context_free_policies() if n in cv]
    fig = figures({n: float(v.mean()) for n, v in cv.items()}, float(oracle.mean()), cf)
    return {"pooled": [str(p) for p in paths], "tasks": len(oracle), **fig,
            "intervals_95": bootstrap_intervals(cv, oracle, fig["best_context_free"])}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=int, default=200)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--sequences", type=int, default=4)
    parser.add_argument("--split", default="test", choices=["train", "validation", "test"])
    parser.add_argument("--rule", default=RULE, choices=["plan", "greedy"], help="the Bayes-adaptive reference's rule")
    parser.add_argument("--samples", type=int, default=SAMPLES, help="posterior samples it plans on (rule plan)")
    parser.add_argument("--distribution", default=None, help="start from TaskDistribution.named(NAME), not the default")
    parser.add_argument("--set", default="{}", help="JSON of TaskDistribution fields that replace the default's")
    parser.add_argument("--seed", type=int, default=0, help="the tasks' seed")
    parser.add_argument("--out", default=None)
    parser.add_argument("--pool", nargs="+", default=None, metavar="RESULT",
                        help="run nothing: the paired figures over the tasks of these result files together")
    args = parser.parse_args(argv)
    if args.pool:
        result = pool(args.pool)
        report(result, args.out)
        return result
    result = measure(args.tasks, args.episodes, args.split, args.sequences, seed=args.seed, out=args.out,
                     rule=args.rule, samples=args.samples, dist=distribution_from_json(args.set, args.distribution))
    result["set"] = json.loads(args.set)
    result["distribution"] = args.distribution or "default"
    report(result, args.out, leave_out=("per_task",))
    return result


if __name__ == "__main__":
    main()
