"""How much can more context be worth? The Bayes-adaptive reference against the ceiling of context.

    python benchmarks/context_value.py [--tasks 20] [--sequences 4] [--split validation] [--loyalty LO,HI ...]
                                       [--set '{"min_subgoals": 4, "share_prob": 0.0}'] [--distribution NAME]
    python benchmarks/context_value.py --candidates '{"name": "now"}' '{"name": "p1024", "particles": 1024}' \
                                       --seeds 1 2 3 --tasks 40 --sequences 8 [--distribution NAME]
    python benchmarks/context_value.py --order-search SEED EPISODES BUDGET_S --tasks 30

Per loyalty prior (h2's loyalty ~ U(LO, HI); default the distribution's own): the exact oracle, the best
context-free heuristic, the Bayes-adaptive reference (greedy rule) after 0..3 context episodes, and the
ceiling of context: the same rule told h1 and every h2 trait (both orders, loyalty, disliked color,
pickiness) but not the episode's order coin, which no number of context episodes can reveal.
`--candidates`: only the reference's own return (cumulative over the episodes after 0..3 contexts), each
candidate paired with the first, with 95% intervals (`reference_candidates`; choose the reference on validation).
`--order-search`: the greedy rule's search for h2's order (h1 told, no disliked color, one episode) against the exact
Bayes-optimal search (`order_search_value`), on the tasks small enough to solve.
Also the posterior after 0..3 episodes: the prior probability it puts on the episode's true order, on
the true disliked color, the h1 particles' effective sample size and the switch aversion's posterior sd.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import time

import numpy as np

from common import report  # noqa: E402
from humans_matter import belief_runs, distribution_from_json, mc  # noqa: E402
from hhrc_suite.tasks.bayes import BeliefPolicy, play_with_belief
from hhrc_suite.tasks.planner import ExactOraclePolicy, expected_optimal_return
from hhrc_suite.tasks.policies import context_free_policies
from hhrc_suite.tasks.rng import make_rngs
from hhrc_suite.tasks.spec import COLOR_INDEX


class TraitsKnown(BeliefPolicy):
    """Told h1 and h2's traits; the episode's order only as h2's coin makes it (loyalty on `order`)."""

    def set_task(self, spec):
        super().set_task(spec)
        idx = spec.subgoal_index
        self.true_prior = np.zeros(len(self.orders))
        self.true_prior[self.order_index[tuple(idx[o] for o in spec.order)]] += spec.h2.loyalty
        self.true_prior[self.order_index[tuple(idx[o] for o in spec.h2.alt_order)]] += 1 - spec.h2.loyalty
        d = COLOR_INDEX[spec.h2.disliked[0]] if spec.h2.disliked else -1
        self.dislike_prior = np.array([1.0 if x == d else 0.0 for x in self.dislikes])
        self.pickiness_prior = spec.h2.pickiness

    def _order_prior(self):
        return self.true_prior


def posterior_stats(spec, ba, k):
    idx = spec.subgoal_index
    prior = ba._order_prior()
    main, alt = (ba.order_index[tuple(idx[o] for o in order)] for order in (spec.order, spec.h2.alt_order))
    dis = ba._dislike_marginal() / ba._dislike_marginal().sum()
    d = COLOR_INDEX[spec.h2.disliked[0]] if spec.h2.disliked else -1
    w = ba.h1_weights()
    a = np.log(ba.p_sw / (1 - ba.p_sw)) - np.log(ba.p_rep / (1 - ba.p_rep))
    return (prior[main] * spec.h2.loyalty + prior[alt] * (1 - spec.h2.loyalty), dis[ba.dislikes.index(d)],
            1 / (w ** 2).sum(), float(np.sqrt(w @ (a - w @ a) ** 2)))


def measure(dist, n, sequences, split) -> dict:
    tasks = dist.sample_many(np.random.default_rng(0), n, split)
    O = float(np.mean([expected_optimal_return(t) for t in tasks]))
    B = max(float(np.mean([mc(t, p, 8, 1000 + i).mean() for i, t in enumerate(tasks)]))
            for p in context_free_policies().values())
    ceil = float(np.mean([belief_runs(t, TraitsKnown(dist, split, told=("h1",), carry=False, seed=i, rule="greedy"),
                                      8, 1000 + i).mean() for i, t in enumerate(tasks)]))
    ba, stats = np.zeros(4), [[] for _ in range(4)]
    for i, t in enumerate(tasks):
        for j in range(sequences):
            pol, rngs = BeliefPolicy(dist, split, seed=i, rule="greedy"), make_rngs(1000 + i + 7919 * (j + 1))
            pol.set_task(t)
            for k in range(4):
                stats[k].append(posterior_stats(t, pol, k))
                ba[k] += play_with_belief(t, pol, rngs.humans, rngs.layout) / (n * sequences)
    closed = lambda x: round((x - B) / (O - B), 3)  # noqa: E731
    return {"loyalty_range": list(dist.loyalty_range), "exact_oracle": round(O, 3), "best_context_free": round(B, 3),
            "bayes_adaptive_0_to_3_closed": [closed(x) for x in ba], "ceiling_of_context_closed": closed(ceil),
            "bayes_adaptive_3_minus_1": round(closed(ba[3]) - closed(ba[1]), 3),
            "ceiling_minus_bayes_adaptive_1": round(closed(ceil) - closed(ba[1]), 3),
            "posterior_0_to_3": {name: [round(float(np.mean([s[c] for s in stats[k]])), 3) for k in range(4)]
                                 for c, name in enumerate(["p_true_order", "p_true_disliked", "h1_ess",
                                                           "sd_switch_aversion"])}}


def reference_candidates(dist, split: str, seeds, n: int, sequences: int, candidates: list[dict]) -> dict:
    """The reference's own return, each candidate (BeliefPolicy keyword arguments, plus "name") paired with the first
    on the same tasks (those of humans_matter.py: `sample_many(default_rng(seed), n, split)`), belief seeds and humans'
    numbers, each estimate the exact oracle's value plus the mean difference from the oracle on the same episodes.
    Cumulative = the sum over the episodes after 0..3 contexts; 95% intervals from a bootstrap over tasks."""
    per = {c["name"]: [] for c in candidates}
    secs = {c["name"]: 0.0 for c in candidates}
    for seed in seeds:
        for i, t in enumerate(dist.sample_many(np.random.default_rng(seed), n, split)):
            qs = [1000 + i + 7919 * (j + 1) for j in range(sequences)]
            oracle = ExactOraclePolicy()
            orc = np.stack([mc(t, oracle, 4, q) for q in qs])
            value = expected_optimal_return(t)
            for c in candidates:
                t0 = time.process_time()
                pol = BeliefPolicy(dist, split, seed=i, **{k: v for k, v in c.items() if k != "name"})
                runs = np.stack([belief_runs(t, pol, 4, q) for q in qs])
                secs[c["name"]] += time.process_time() - t0
                per[c["name"]].append(value + (runs - orc).mean(axis=0))
    rng = np.random.default_rng(0)
    base = np.array(per[candidates[0]["name"]])
    idx = rng.integers(0, len(base), size=(4000, len(base)))
    ci = lambda v: [round(float(x), 3) for x in np.percentile(v[idx].mean(axis=1), [2.5, 97.5])]  # noqa: E731
    out = {}
    for name, rows in per.items():
        P = np.array(rows)
        cum, d = P.sum(axis=1), P.sum(axis=1) - base.sum(axis=1)
        out[name] = {"after_0_to_3": P.mean(axis=0).round(3).tolist(), "cumulative": round(float(cum.mean()), 3),
                     "cumulative_ci": ci(cum), "minus_first": round(float(d.mean()), 3), "minus_first_ci": ci(d),
                     "cpu_s_per_task": round(secs[name] / len(P), 3)}
    return {"tasks": len(base), "seeds": list(seeds), "candidates": out}


def order_search_value(spec, budget_s: float = 20.0) -> float:
    """Exact Bayes-optimal value of one episode with h2's order unknown (uniform over all orders), h1 known and no
    disliked color: expectimax over (game state, the set of orders consistent with what was seen; uniform on it, as every
    consistent order gives a seen outcome the same probability). TimeoutError past `budget_s` (4 sub-goals: usually)."""
    import sys

    from hhrc_suite.tasks.game import WAIT, Game

    sys.setrecursionlimit(100_000)
    n, t0, memo = len(spec.subgoals), time.time(), {}
    orders = list(itertools.permutations(range(n)))

    def value(g, S):
        if g.position >= n or g.t >= spec.horizon:
            return 0.0
        key = (g.key(), S)
        if key in memo:
            return memo[key]
        if time.time() - t0 > budget_s:
            raise TimeoutError
        acts = [int(a) for a in np.flatnonzero(g.legal_mask()[:WAIT])] + ([WAIT] if g.waiting_matters() and g.fatigue else [])
        best = -np.inf
        for a in acts:
            seen = {}  # what the robot sees -> [probability, reward, game after, orders that give it]
            for o in S:
                go = g.fork()
                go.order = orders[o]
                for p, d in go.branches(a):
                    g2 = go.fork()
                    r, ev = g2.resolve(a, d)
                    seen.setdefault((ev.outcome, ev.hesitated, ev.subgoal, g2.key()), [p, r, g2, set()])[3].add(o)
            best = max(best, sum(len(O) / len(S) * p * (r + value(g2, frozenset(O))) for p, r, g2, O in seen.values()))
        memo[key] = best
        return best

    return value(Game(spec, spec.h1, np.zeros(spec.horizon), order=orders[0]), frozenset(range(len(orders))))


def order_search(seed: int, n: int, episodes: int, budget_s: float) -> dict:
    """The greedy rule told h1 (no memory) against `order_search_value` on the default distribution's validation tasks
    with no disliked colors, every order as the truth in turn (`episodes` each); tasks that time out are left out."""
    from hhrc_suite.tasks.planner import Rules, TablePlanner
    from hhrc_suite.tasks.spec import H2Traits

    dist = dataclasses.replace(distribution_from_json("{}"), dislike_prob=0.0)
    rows = []
    for i, spec in enumerate(dist.sample_many(np.random.default_rng(seed), n, "validation")):
        names = [sg.name for sg in spec.subgoals]
        spec = spec.with_h2(H2Traits(alt_order=tuple(spec.order), loyalty=1.0, disliked=(), pickiness=0.0))
        try:
            best = order_search_value(spec, budget_s)
        except TimeoutError:
            continue
        greedy, oracle = [], []
        for j, o in enumerate(itertools.permutations(range(len(names)))):
            so = dataclasses.replace(spec, order=tuple(names[x] for x in o)).with_h2(
                H2Traits(alt_order=tuple(names[x] for x in o), loyalty=1.0, disliked=(), pickiness=0.0))
            rules = Rules(so, so.h1, o)
            oracle.append(TablePlanner(rules).value(rules.start()))
            pol = BeliefPolicy(dist, "validation", told=("h1",), carry=False, seed=i)
            greedy.append(belief_runs(so, pol, episodes, 7000 + 31 * i + j))
        g = np.concatenate(greedy)
        rows.append({"task": i, "subgoals": len(names), "bayes_optimal": best, "greedy": float(g.mean()),
                     "greedy_se": float(g.std(ddof=1) / np.sqrt(len(g))), "oracle": float(np.mean(oracle))})
    d = np.array([r["bayes_optimal"] - r["greedy"] for r in rows])
    return {"tasks_solved": len(rows), "bayes_optimal_minus_greedy": round(float(d.mean()), 3),
            "se": round(float(np.sqrt(sum(r["greedy_se"] ** 2 for r in rows)) / max(len(rows), 1)), 3),
            "oracle_minus_greedy": round(float(np.mean([r["oracle"] - r["greedy"] for r in rows])), 3), "per_task": rows}


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", type=int, default=20)
    parser.add_argument("--sequences", type=int, default=4)
    parser.add_argument("--split", default="validation", choices=["train", "validation", "test"])
    parser.add_argument("--loyalty", nargs="*", default=[], help="LO,HI loyalty priors besides the default")
    parser.add_argument("--set", default="{}", help="JSON of TaskDistribution fields that replace the default's")
    parser.add_argument("--distribution", default=None, help="start from TaskDistribution.named(NAME)")
    parser.add_argument("--candidates", nargs="+", default=None, metavar="JSON",
                        help="run only the reference's own return per candidate ({\"name\": ..., BeliefPolicy kwargs})")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1], help="task seeds (with --candidates)")
    parser.add_argument("--out", default=None)
    parser.add_argument("--order-search", nargs=3, type=float, default=None, metavar=("SEED", "EPISODES", "BUDGET_S"),
                        help="only: the greedy rule's search for h2's order against the exact Bayes-optimal one")
    args = parser.parse_args(argv)
    if args.order_search:
        seed, episodes, budget = args.order_search
        out = order_search(int(seed), args.tasks, int(episodes), budget)
        report(out, args.out, leave_out=("per_task",))
        return out
    base = distribution_from_json(args.set, args.distribution)
    if args.candidates:
        out = {"split": args.split, "distribution": args.distribution or "default", "sequences": args.sequences,
               **reference_candidates(base, args.split, args.seeds, args.tasks, args.sequences,
                                      [json.loads(c) for c in args.candidates])}
        report(out, args.out)
        return out
    dists = [base] + [dataclasses.replace(base, loyalty_range=tuple(map(float, s.split(",")))) for s in args.loyalty]
    out = {"split": args.split, "tasks": args.tasks, "sequences": args.sequences, "set": json.loads(args.set),
           "runs": [measure(d, args.tasks, args.sequences, args.split) for d in dists]}
    report(out, args.out)
    return out


if __name__ == "__main__":
    main()
