"""Which hidden part is the gap to the oracle: h2's order or h1's profile?

    python benchmarks/which_hidden_part.py [--seeds 0 1 2] [--episodes 10]
                                           [--out benchmarks/results/which_hidden_part.json]

On the held-out tasks of the main job (`hhrc-train --seed S` samples the same ones), the mean
return of the oracle (told both), of the best heuristic (told neither), and of two half-oracles:
"order-known" hands over a color that fits h2's true current sub-goal (ties: repeat the last
color, the heuristic's rule) and "profile-known" is the heuristic with its tie-break chosen from
h1's true profile (repeat if h1 drops less on repeats). Whichever half-oracle closes the gap is
what a learner must infer from context; this is the measurement behind the slot-structured latent.
With the new humans (issue 12: several h1 mistakes, h2 traits), `humans_matter.py` measures the
half-oracles properly (a posterior over the part not told) against the exact oracle.
"""

from __future__ import annotations

import argparse

import numpy as np

from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)
from hhrc_suite.tasks import HeuristicPolicy, OraclePolicy
from hhrc_suite.tasks.episode import mean_return
from hhrc_suite.tasks.spec import MAX_COLORS
from hhrc_suite.training.experiment import ExperimentConfig, sample_tasks


class OrderKnown:
    """Told h2's order (through the game): a color that fits h2's current sub-goal, repeat on ties."""

    name = "order-known"

    def reset(self) -> None:
        pass

    def act(self, obs, mask, rng, game=None) -> int:
        fits = np.array([bool(mask[c]) and game.fits(c) for c in range(MAX_COLORS)], float)
        if game.last_color >= 0:
            fits[game.last_color] *= 1.5  # repeat among fitting colors
        value = np.where(mask, fits, -np.inf)
        return int(rng.choice(np.flatnonzero(value == value.max())))


class ProfileKnown:
    """Told h1's profile: the heuristic whose tie-break suits it."""

    name = "profile-known"

    def reset(self) -> None:
        pass

    def act(self, obs, mask, rng, game=None) -> int:
        p = game.profile
        prefer = "repeat" if p.drop_repeat <= p.drop_switch else "switch"
        return HeuristicPolicy(prefer).act(obs, mask, rng)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--out", default="benchmarks/results/which_hidden_part.json")
    args = parser.parse_args(argv)
    policies = {"oracle": OraclePolicy(), "order-known": OrderKnown(), "profile-known": ProfileKnown(),
                "heuristic-repeat": HeuristicPolicy("repeat"), "heuristic-switch": HeuristicPolicy("switch")}
    per_seed = {}
    for seed in args.seeds:
        tasks = sample_tasks(ExperimentConfig(seed=seed))["heldout"]
        per_seed[seed] = {name: float(np.mean([mean_return(t, p, args.episodes, seed=50_000 + i)
                                               for i, t in enumerate(tasks)]))
                          for name, p in policies.items()}
    result = {"split": "heldout", "seeds": args.seeds, "episodes": args.episodes, "mean_return": per_seed,
              "mean_over_seeds": {name: float(np.mean([r[name] for r in per_seed.values()])) for name in policies}}
    report(result, args.out)
    return result


if __name__ == "__main__":
    main()
