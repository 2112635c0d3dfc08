"""The Bayes-adaptive reference and the half-oracles: planning on a posterior over the hidden part.

`BeliefPolicy` knows the task distribution (the prior) and whatever it is told, and keeps the
posterior over the rest from everything it saw on the task, within and across episodes:

- h1: particles drawn from the prior of the task's region, weighted by the likelihood of every
  drop, mis-pass and hesitation (or their absence) seen (the formulas of `humans.py`).
- h2: exact over the episode's order (every permutation of the sub-goals) jointly with the
  disliked color (none, or one of the colors a need offers as a choice), pickiness at the prior
  mean; across episodes, exact over (order, other order) pairs with loyalty on a 5-point grid over
  the prior's range, from the
  posteriors of the episodes' orders, which gives the next episode's order prior.

Two rules act on the posterior (`rule=`). "greedy" (the default): each legal color scores
E[placed] / E[steps] under the posterior (h1 and h2 parts independent), and it WAITs when the
expected hesitation steps it saves over the next `WAIT_LOOKAHEAD` (2) handovers exceed the one step a
wait costs (3 until 2026-12-24: it waited too often; the reference's own validation return rose
with 2). "plan": the exact planner on hypotheses drawn from the posterior (posterior sampling, or
a QMDP over `samples` draws; `posterior_planning.py`); on the validation region it did not beat the
greedy rule and costs 30-500x more (docs/game.md). Both are lower bounds of the Bayes-optimal return.
`told=("h1",)` or `("h2",)` makes it a half-oracle: that part is set to the truth (h2's truth is
this episode's order, the disliked color and pickiness) and not learned; the other is filtered
within the episode from the prior only (`carry=False`: no memory across episodes).
"""

from __future__ import annotations

import itertools

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.game import DROPPED, MISPASSED, PLACED, REFUSED, WAIT
from hhrc_suite.tasks.posterior_planning import PosteriorPlanning
from hhrc_suite.tasks.spec import COLOR_INDEX, MAX_COLORS

WAIT_LOOKAHEAD = 2  # was 3: on validation 3 waits too often (docs/game.md, 2026-12-24, eighth session)
RULE, SAMPLES = "greedy", 1  # the default rule: "plan" is not yet shown better on the validation region (docs/game.md)


class BeliefPolicy:
    def __init__(self, distribution, split: str = "test", told: tuple[str, ...] = (), particles: int = 64,
                 carry: bool = True, seed: int = 0, pickiness: float | None = None, rule: str = RULE,
                 samples: int = SAMPLES, wait_lookahead: int = WAIT_LOOKAHEAD, pickiness_grid: int = 0):
        if rule not in ("plan", "greedy"):
            raise ValueError(f"rule: 'plan' (the exact planner on posterior samples) or 'greedy', got {rule!r}")
        self.dist, self.split, self.told, self.carry = distribution, split, tuple(told), carry
        self.n_particles, self.seed, self.rule = particles, seed, rule
        lo, hi = distribution.pickiness_range
        self.pickiness_prior = (lo + hi) / 2 if pickiness is None else pickiness
        # pickiness_grid > 0: pickiness learned on that many midpoints of the prior's range (0: held at its mean)
        self.pickiness_grid = pickiness_grid
        self.wait_lookahead = wait_lookahead
        # the default rule keeps the reference's plain name; the other rule is named after it
        self.name = (("bayes-adaptive" if not told else "half-oracle-" + "+".join(told))
                     + ("" if rule == RULE else f"-{rule}"))
        self.plan = PosteriorPlanning(samples) if rule == "plan" else None
        self.spec = None

    # ---- a new task --------------------------------------------------------------------------
    def set_task(self, spec) -> None:
        """Forget everything: a new task, the prior again."""
        self.spec = spec
        rng = np.random.default_rng(self.seed)
        if "h1" in self.told:
            self.profiles = [spec.h1]
        else:
            self.profiles = [self.dist.sample_profile(rng, self.split) for _ in range(self.n_particles)]
        self._h1_tables()
        self.h1_logw = np.zeros(len(self.profiles))
        n = len(spec.subgoals)
        self.orders = list(itertools.permutations(range(n)))
        self.order_index = {o: i for i, o in enumerate(self.orders)}
        choice = sorted({COLOR_INDEX[c] for sg in spec.subgoals for nd in sg.needs if len(nd.colors) > 1
                         for c in nd.colors})
        self.dislikes = [-1] + choice
        pd = self.dist.dislike_prob
        self.dislike_prior = np.array([1 - pd] + [pd / len(choice)] * len(choice)) if choice else np.ones(1)
        if self.pickiness_grid > 0 and "h2" not in self.told:
            lo, hi = self.dist.pickiness_range
            self.picks = list(lo + (hi - lo) * (np.arange(self.pickiness_grid) + 0.5) / self.pickiness_grid)
        else:
            self.picks = [self.pickiness_prior]
        self.episode_orders: list[np.ndarray] = []  # per finished episode: posterior over its order
        self._dis_post = None  # (disliked color, pickiness) after the last episode: a new task forgets it too
        self.needs = [[(sum(1 << COLOR_INDEX[c] for c in nd.colors)) for nd in sg.needs] for sg in spec.subgoals]
        if self.plan is not None:
            self.plan.reset_task(spec)

    def _h1_tables(self) -> None:
        P, F = len(self.profiles), humans.FATIGUE_CAP
        self.p_rep = np.array([p.drop_repeat for p in self.profiles])
        self.p_sw = np.array([p.drop_switch for p in self.profiles])
        self.p_hes = np.array([[humans.hesitate_probability(p, f) for f in range(F + 1)] for p in self.profiles])
        self.p_mis = np.array([[humans.mispass_probability(p, k) for k in range(MAX_COLORS + 1)]
                               for p in self.profiles])
        assert self.p_hes.shape == (P, F + 1)

    def _order_prior(self) -> np.ndarray:
        """Prior over this episode's order: exact over (order, other order, loyalty) given past episodes."""
        m = len(self.orders)
        if not self.carry or not self.episode_orders or m == 1:
            return np.full(m, 1.0 / m)
        post = np.stack(self.episode_orders)  # (E, m): each episode's posterior over its order
        prior = np.zeros(m)
        total = 0.0
        lo, hi = self.dist.loyalty_range
        for q in np.linspace(lo, hi, 7)[1:-1]:
            # like[e, M, A] = sum_o post[e, o] (q [o = M] + (1 - q) [o = A])
            like = q * post[:, :, None] + (1 - q) * post[:, None, :]
            joint = np.prod(like, axis=0)
            np.fill_diagonal(joint, 0.0)
            w = joint.sum()
            total += w
            prior += q * joint.sum(axis=1) + (1 - q) * joint.sum(axis=0)
        return prior / prior.sum() if total > 0 else np.full(m, 1.0 / m)

    # ---- an episode -------------------------------------------------------------------------
    def reset(self) -> None:
        self._game_started = False

    def _start_episode(self, game) -> None:
        self._game_started = True
        if not self.carry:
            self.h1_logw = np.zeros(len(self.profiles))
        if "h2" in self.told:
            self.h2_orders = [game.order]
            d = [COLOR_INDEX[c] for c in game.spec.h2.disliked] if game.spec.h2 else []
            self.h2_dislike = [d[0] if d else -1]
            self.h2_w = np.ones(1)
            self.pickiness = game.spec.h2.pickiness if game.spec.h2 else 0.0
            self.h2_pick = [self.pickiness]
            return
        self.pickiness = self.pickiness_prior
        order_p = self._order_prior()
        g = len(self.picks)
        prior = np.repeat(self.dislike_prior, g) / g  # (dislike, pickiness) jointly, the pickiness grid uniform
        dis_p = self._dis_post if self.carry and self._dis_post is not None else prior
        self.h2_orders = [o for o in self.orders for _ in self.dislikes for _ in self.picks]
        self.h2_dislike = [d for _ in self.orders for d in self.dislikes for _ in self.picks]
        self.h2_pick = [q for _ in self.orders for _ in self.dislikes for q in self.picks]
        self.h2_w = (order_p[:, None] * dis_p[None, :]).ravel()
        self._episode_order_prior = order_p

    def _dislike_marginal(self) -> np.ndarray:
        post = self._dis_post
        return self.dislike_prior if post is None else post.reshape(len(self.dislikes), -1).sum(axis=1)

    def end_episode(self) -> None:
        """Fold this episode's posterior over its order (and the disliked color) into the memory."""
        if not self._game_started or "h2" in self.told:
            return
        m, k = len(self.orders), len(self.dislikes) * len(self.picks)
        w = self.h2_w.reshape(m, k)
        w = w / w.sum() if w.sum() > 0 else np.full((m, k), 1.0 / (m * k))
        # the episode's own evidence about its order: posterior / prior (the prior holds the past episodes)
        prior = self._episode_order_prior
        like = np.where(prior > 0, w.sum(axis=1) / np.maximum(prior, 1e-300), 0.0)
        self.episode_orders.append(like / like.sum() if like.sum() > 0 else np.full(m, 1.0 / m))
        self._dis_post = w.sum(axis=0)

    # ---- scoring --------------------------------------------------------------------------
    def h1_weights(self) -> np.ndarray:
        """Posterior weights of the h1 particles (`profiles`)."""
        w = np.exp(self.h1_logw - self.h1_logw.max())
        return w / w.sum()

    def _fits(self, order, game, color: int) -> bool:
        pos = game.position
        if pos >= len(order):
            return False
        s = order[pos]
        bit = 1 << color
        return any(left > 0 and m & bit for left, m in zip(game.remaining[s], self.needs[s]))

    def _p_accept(self, game, color: int) -> float:
        """P(h2 places a block of `color` now) under the h2 posterior."""
        total = 0.0
        for w, order, d, q in zip(self.h2_w, self.h2_orders, self.h2_dislike, self.h2_pick):
            if w > 0 and self._fits(order, game, color):
                total += w * (1 - q if color == d else 1.0)
        s = self.h2_w.sum()
        return total / s if s > 0 else 0.0

    def act(self, obs, mask, rng, game=None) -> int:
        if game is None:
            raise ValueError("game: the belief policy reads the game's visible state and, where told, its hidden part")
        if not self._game_started:
            self._start_episode(game)
            if self.plan is not None:
                self.plan.start_episode(self, rng)
        if self.plan is not None:
            action = self.plan.act(self, game, mask, rng)
            if action is not None:
                return action
        w1 = self.h1_weights()
        f = min(game.fatigue, humans.FATIGUE_CAP)
        in_play = game.colors_in_play()
        p_mis = self.p_mis[:, in_play]
        p_hes = self.p_hes[:, f]
        scores = {}
        for c in np.flatnonzero(mask[:MAX_COLORS]):
            c = int(c)
            switched = game.last_color != humans.NO_COLOR and c != game.last_color
            p_d = self.p_sw if switched else self.p_rep
            through = (1 - p_d) * (1 - p_mis)
            steps = 1 + (1 - p_d) * p_mis + through * p_hes
            scores[c] = float(w1 @ through) * self._p_accept(game, c) / float(w1 @ steps)
        top = max(scores.values())
        best = [c for c, v in scores.items() if v >= top - 1e-9]
        if len(mask) > WAIT and mask[WAIT]:  # from the belief only (the true profile stays hidden)
            n = self.wait_lookahead
            ahead = [min(f + j, humans.FATIGUE_CAP) for j in range(n)]
            fresh = [min(j, humans.FATIGUE_CAP) for j in range(n)]
            saved = float(w1 @ (self.p_hes[:, ahead].sum(axis=1) - self.p_hes[:, fresh].sum(axis=1)))
            if saved > 1.0:
                return WAIT
        return int(best[0] if len(best) == 1 else rng.choice(best))

    # ---- learning from what happened ---------------------------------------------------------
    def observe(self, game_before: dict, action: int, event) -> None:
        """Update the posterior with one step (`game_before`: position, fatigue, last color, colors in play,
        remaining)."""
        if action == WAIT or event.outcome == 0:
            return
        c, f = action, min(game_before["fatigue"], humans.FATIGUE_CAP)
        switched = game_before["last_color"] != humans.NO_COLOR and c != game_before["last_color"]
        p_d = self.p_sw if switched else self.p_rep
        p_m = self.p_mis[:, game_before["in_play"]]
        if event.outcome == DROPPED:
            like = p_d
        elif event.outcome == MISPASSED:
            like = (1 - p_d) * p_m
        else:
            p_h = self.p_hes[:, f]
            like = (1 - p_d) * (1 - p_m) * (p_h if event.hesitated else 1 - p_h)
        self.h1_logw = self.h1_logw + np.log(np.maximum(like, 1e-300))
        if event.outcome in (PLACED, REFUSED):
            self._observe_h2(game_before, c, event)

    def _observe_h2(self, before: dict, c: int, event) -> None:
        pos, remaining = before["position"], before["remaining"]
        new = np.array(self.h2_w, dtype=float)
        for i, (order, d, q) in enumerate(zip(self.h2_orders, self.h2_dislike, self.h2_pick)):
            if new[i] == 0:
                continue
            s = order[pos] if pos < len(order) else -1
            fits = s >= 0 and any(left > 0 and m & (1 << c) for left, m in zip(remaining[s], self.needs[s]))
            p_refuse = (q if c == d else 0.0) if fits else 1.0
            if event.outcome == PLACED:
                new[i] *= (1 - p_refuse) * (s == event.subgoal)
            else:
                new[i] *= p_refuse
        if new.sum() > 0:
            self.h2_w = new / new.sum()


def state_before(game) -> dict:
    """What `BeliefPolicy.observe` reads of the game as it was before a step (take it before `game.step`)."""
    return {"position": game.position, "fatigue": game.fatigue, "last_color": game.last_color,
            "in_play": game.colors_in_play(), "remaining": [list(r) for r in game.remaining]}


def play_with_belief(spec, policy: BeliefPolicy, humans_rng, policy_rng) -> float:
    """One episode of a `BeliefPolicy` (it observes every step); the belief carries to the next call."""
    from hhrc_suite.tasks.episode import new_game
    from hhrc_suite.tasks.observation import encode

    game = new_game(spec, humans_rng)
    policy.reset()
    total = 0.0
    obs = None
    while not game.over:
        before = state_before(game)
        action = policy.act(obs, game.legal_mask(), policy_rng, game=game)
        reward, event = game.step(action)
        policy.observe(before, action, event)
        total += reward
    policy.end_episode()
    return total
