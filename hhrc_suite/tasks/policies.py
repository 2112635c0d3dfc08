"""Baseline policies over the rules: random, hand-written heuristics, the greedy oracle.

Random and heuristic policies see only what the agent sees (the observation and
the action mask), so they ignore the hidden part of a task. The greedy oracle
(`OraclePolicy`, named "greedy-oracle") is told the hidden part and plans two
handovers ahead; the exact oracle is `planner.ExactOraclePolicy`.
All share one interface: `reset()` at an episode's start, then
`act(obs, mask, rng, game=None) -> action`. Only the oracles read `game`.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks import observation as ob
from hhrc_suite.tasks.game import WAIT
from hhrc_suite.tasks.spec import MAX_COLORS, MAX_SUBGOALS


class RandomPolicy:
    name = "random"

    def reset(self) -> None:
        pass

    def act(self, obs, mask, rng, game=None) -> int:
        return int(rng.choice(np.flatnonzero(mask)))


def _fatigue(obs) -> int:
    return int(round(float(obs[ob.FATIGUE]) * humans.FATIGUE_CAP))


class HeuristicPolicy:
    """Hand over what most probably fits, remembering refusals.

    While h2's current sub-goal is unknown (no not-done sub-goal is partly
    built), every open sub-goal is a candidate except those that accept a color
    h2 refused since the last sub-goal was finished. The policy hands over the
    color that fits the most candidates (the observation's CANDIDATE_FIT); ties
    go to repeating the last color (`prefer="repeat"`) or to a change of color
    (`prefer="switch"`).
    """

    def __init__(self, prefer: str = "repeat", wait_every: int = 0):
        if prefer not in ("repeat", "switch"):
            raise ValueError(f"prefer: 'repeat' or 'switch', got {prefer!r}")
        if not 0 <= wait_every <= humans.FATIGUE_CAP:
            raise ValueError(f"wait_every: 0 (never) to {humans.FATIGUE_CAP}, got {wait_every!r}")
        self.prefer = prefer
        self.wait_every = wait_every  # WAIT once this many handovers followed the last wait
        self.name = f"heuristic-{prefer}" + (f"-wait{wait_every}" if wait_every else "")

    def reset(self) -> None:
        pass

    def act(self, obs, mask, rng, game=None) -> int:
        if self.wait_every and _fatigue(obs) >= self.wait_every and len(mask) > WAIT and mask[WAIT]:
            return WAIT
        mask = mask[:MAX_COLORS]
        score = obs[ob.CANDIDATE_FIT].astype(float)
        last = obs[ob.LAST_COLOR]
        last_color = int(np.argmax(last)) if last.any() else -1
        bonus = np.zeros(MAX_COLORS)
        if last_color >= 0:
            if self.prefer == "repeat":
                bonus[last_color] = 0.5 / MAX_SUBGOALS  # below any difference in the fraction of candidates
            else:
                bonus += 0.5 / MAX_SUBGOALS
                bonus[last_color] = 0.0
        value = np.where(mask, score + bonus * (score > 0), -np.inf)
        best = np.flatnonzero(np.isclose(value, value.max(), rtol=0.0, atol=1e-6))
        return int(rng.choice(best))


class OraclePolicy:
    """The greedy oracle: told h2's order and h1's profile; plans two handovers ahead over the rules.

    For each legal color it takes the probability that the block is placed now
    (it fits h2's true current sub-goal and h1 keeps hold of it), plus, as a
    tie-break, the best such probability for the next handover after it is
    placed. Reads the true game state, so it needs `game`.
    """

    name = "greedy-oracle"

    def reset(self) -> None:
        pass

    @staticmethod
    def _p_place(game, color: int, last_color: int) -> float:
        if not game.fits(color):
            return 0.0
        return 1.0 - humans.drop_probability(game.profile, color, last_color)

    def act(self, obs, mask, rng, game=None) -> int:
        if game is None:
            raise ValueError("game: the oracle is told the hidden part and needs the true game state")
        return int(rng.choice(self.best_actions(game, mask)))

    def best_actions(self, game, mask=None) -> list[int]:
        """The colors `act` chooses among at random (`planner.policy_value` evaluates it exactly)."""
        mask = game.legal_mask() if mask is None else mask
        legal = np.flatnonzero(mask[:MAX_COLORS])
        best_value, best = -1.0, []
        for c in legal:
            p_now = self._p_place(game, int(c), game.last_color)
            p_next = 0.0
            if p_now > 0:
                p_next = self._best_next(game, int(c))
            value = p_now + 1e-3 * p_next
            if value > best_value + 1e-12:
                best_value, best = value, [int(c)]
            elif abs(value - best_value) <= 1e-12:
                best.append(int(c))
        return best

    def _best_next(self, game, color: int) -> float:
        """Best placement probability at the next step, if `color` is placed now (asked of a copy)."""
        what_if = game.fork()
        slot, need = what_if.current_slot, what_if.place_target(color)
        what_if.pool[color] -= 1
        what_if.remaining[slot][need] -= 1
        if not any(what_if.remaining[slot]):
            return 1.0  # the sub-goal is finished: the next one starts fresh
        return max((self._p_place(what_if, c, color) for c in range(MAX_COLORS) if what_if.pool[c] > 0), default=0.0)


def baseline_policies() -> dict:
    """The fast baselines (training scores against these; the exact oracle is `planner.ExactOraclePolicy`)."""
    return {
        "random": RandomPolicy(),
        "heuristic-repeat": HeuristicPolicy("repeat"),
        "heuristic-switch": HeuristicPolicy("switch"),
        "oracle": OraclePolicy(),
    }


def context_free_policies() -> dict:
    """Every hand-written policy that ignores the hidden part: the candidates for "best context-free"."""
    out = {}
    for prefer in ("repeat", "switch"):
        for k in (0, 2, 3, 4):
            policy = HeuristicPolicy(prefer, k)
            out[policy.name] = policy
    return out
