"""Acting by planning on a posterior: the exact planner (`planner.py`) run on hypotheses drawn from it.

`PosteriorPlanning(samples)` serves `bayes.BeliefPolicy`. At an episode's start it draws `samples`
hypotheses from the belief: an h1 particle by its posterior weight and an h2 (order, disliked color)
by theirs. Each step it takes the action whose mean over the hypotheses of the exact planner's Q is
highest: one sample is posterior sampling (Thompson, per episode), several a QMDP over a posterior
sample. A hypothesis the episode contradicts (its h2 weight falls to 0) is redrawn from the current
posterior, keeping its h1 particle. Planners are cached per (particle, order, disliked color).
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from hhrc_suite.tasks.planner import TIE, Rules, TablePlanner
from hhrc_suite.tasks.spec import COLOR_NAMES, H2Traits

CACHE_BYTES = 400 * 2**20  # value tables kept per task (a large task's table is ~100 MB)


class PosteriorPlanning:
    def __init__(self, samples: int = 1, cache: int = 32):
        if samples < 1:
            raise ValueError(f"samples: at least 1 hypothesis to plan on, got {samples!r}")
        self.samples, self.cache_size = samples, cache
        self.planners: OrderedDict = OrderedDict()
        self.built = 0  # planners built for this task (the cost)

    def reset_task(self, spec) -> None:
        """A new run on `spec`: planners stay cached while the task is the same (particles come from a fixed seed)."""
        if getattr(self, "spec", None) is None or spec.to_json() != self.spec.to_json():
            self.planners.clear()
            self.built = 0
        self.spec = spec

    def start_episode(self, belief, rng) -> None:
        w1 = belief.h1_weights()
        particles = rng.choice(len(w1), size=self.samples, p=w1)
        self.draws = [[int(i), self._draw_h2(belief, rng)] for i in particles]

    @staticmethod
    def _draw_h2(belief, rng) -> int:
        w = np.asarray(belief.h2_w, dtype=float)
        return int(rng.choice(len(w), p=w / w.sum()))

    def _planner(self, belief, particle: int, h2: int) -> TablePlanner:
        order, d, pickiness = tuple(belief.h2_orders[h2]), belief.h2_dislike[h2], belief.h2_pick[h2]
        key = (particle, order, d, pickiness)
        planner = self.planners.get(key)
        if planner is None:
            traits = H2Traits(alt_order=tuple(self.spec.order), loyalty=1.0,
                              disliked=(COLOR_NAMES[d],) if d >= 0 else (), pickiness=pickiness if d >= 0 else 0.0)
            rules = Rules(self.spec.with_h2(traits), belief.profiles[particle], order, all_waits=True)
            planner = self.planners[key] = TablePlanner(rules)
            self.built += 1
            while len(self.planners) > 1 and (len(self.planners) > self.cache_size
                                              or self._cached_bytes() > CACHE_BYTES):
                self.planners.popitem(last=False)
        else:
            self.planners.move_to_end(key)
        return planner

    def _cached_bytes(self) -> int:
        return sum(p.V.nbytes for p in self.planners.values())

    @staticmethod
    def _state(rules: Rules, game) -> tuple:
        """`game.key()` as a planner for another h1 keys it (it may track the last color or fatigue)."""
        return (tuple(game.pool), tuple(n for r in game.remaining for n in r), game.position, game.k_start, game.t,
                game.last_color if rules.uses_last else -1, game.fatigue if rules.uses_fatigue else 0)

    def act(self, belief, game, mask, rng) -> int | None:
        """The action of highest mean Q over the hypotheses, or None where no planner knows the state."""
        legal = [int(a) for a in np.flatnonzero(mask)]
        total = np.zeros(len(legal))
        for draw in self.draws:
            if belief.h2_w[draw[1]] <= 0.0:
                draw[1] = self._draw_h2(belief, rng)
            planner = self._planner(belief, *draw)
            state = self._state(planner.rules, game)
            try:
                for n, a in enumerate(legal):
                    total[n] += sum(p * (r + planner.value(nxt)) for p, r, nxt in planner.rules.transitions(state, a))
            except KeyError:
                return None
        best = [a for a, q in zip(legal, total) if q >= total.max() - TIE * len(self.draws)]
        return best[0] if len(best) == 1 else int(rng.choice(best))
