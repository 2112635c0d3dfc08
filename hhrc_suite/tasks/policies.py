"""Baseline policies over the rules: random, hand-written heuristics, the oracle.

Random and heuristic policies see only what the agent sees (the observation and
the action mask), so they ignore the hidden part of a task. The oracle is told
the hidden part (h2's order and h1's profile) and plans over the rules with it.
All share one interface: `reset()` at an episode's start, then
`act(obs, mask, rng, game=None) -> color`. Only the oracle reads `game`.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks import observation as ob
from hhrc_suite.tasks.spec import MAX_COLORS, MAX_SUBGOALS


class RandomPolicy:
    name = "random"

    def reset(self) -> None:
        pass

    def act(self, obs, mask, rng, game=None) -> int:
        return int(rng.choice(np.flatnonzero(mask)))


def _slots(obs: np.ndarray) -> np.ndarray:
    return obs[ob.SLOTS].reshape(MAX_SUBGOALS, ob.SLOT_FEATURES)


class HeuristicPolicy:
    """Hand over what most probably fits, remembering refusals.

    While h2's current sub-goal is unknown (no not-done sub-goal is partly
    built), every open sub-goal is a candidate except those that accept a color
    h2 refused since the last sub-goal was finished. The policy hands over the
    color that fits the most candidates; ties go to repeating the last color
    (`prefer="repeat"`) or to a change of color (`prefer="switch"`).
    """

    def __init__(self, prefer: str = "repeat"):
        if prefer not in ("repeat", "switch"):
            raise ValueError(f"prefer: 'repeat' or 'switch', got {prefer!r}")
        self.prefer = prefer
        self.name = f"heuristic-{prefer}"
        self.reset()

    def reset(self) -> None:
        self._excluded: set[int] = set()
        self._done_count = 0

    def act(self, obs, mask, rng, game=None) -> int:
        slots = _slots(obs)
        present, done, progress = slots[:, 0] > 0, slots[:, 1] > 0, slots[:, 2]
        accept = slots[:, 4:]
        open_slots = present & ~done
        if int(done.sum()) != self._done_count:  # a sub-goal finished: a new one began
            self._done_count = int(done.sum())
            self._excluded = set()
        last = obs[ob.LAST_COLOR]
        if last.any() and obs[ob.LAST_OUTCOME][1] > 0:  # refused: current one does not take it
            refused = int(np.argmax(last))
            self._excluded |= {s for s in np.flatnonzero(open_slots) if accept[s, refused] > 0}
        started = open_slots & (progress > 0)
        if started.any():
            candidates = started
        else:
            candidates = open_slots.copy()
            for s in self._excluded:
                candidates[s] = False
            if not candidates.any():
                candidates = open_slots
        score = (accept[candidates] > 0).sum(axis=0).astype(float)
        last_color = int(np.argmax(last)) if last.any() else -1
        bonus = np.zeros(MAX_COLORS)
        if last_color >= 0:
            if self.prefer == "repeat":
                bonus[last_color] = 0.5
            else:
                bonus += 0.5
                bonus[last_color] = 0.0
        value = np.where(mask, score + bonus * (score > 0), -np.inf)
        best = np.flatnonzero(value == value.max())
        return int(rng.choice(best))


class OraclePolicy:
    """Told h2's order and h1's profile; plans two handovers ahead over the rules.

    For each legal color it takes the probability that the block is placed now
    (it fits h2's true current sub-goal and h1 keeps hold of it), plus, as a
    tie-break, the best such probability for the next handover after it is
    placed. Reads the true game state, so it needs `game`.
    """

    name = "oracle"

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
        legal = np.flatnonzero(mask)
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
        return int(rng.choice(best))

    def _best_next(self, game, color: int) -> float:
        """Best placement probability at the next step, if `color` is placed now."""
        slot = game.current_slot
        need = game._place_target(color)
        game.pool[color] -= 1
        game.remaining[slot][need] -= 1
        try:
            if not any(game.remaining[slot]):
                return 1.0  # the sub-goal is finished: the next one starts fresh
            return max(
                (self._p_place(game, c, color) for c in range(MAX_COLORS) if game.pool[c] > 0), default=0.0
            )
        finally:
            game.pool[color] += 1
            game.remaining[slot][need] += 1


def baseline_policies() -> dict:
    return {
        "random": RandomPolicy(),
        "heuristic-repeat": HeuristicPolicy("repeat"),
        "heuristic-switch": HeuristicPolicy("switch"),
        "oracle": OraclePolicy(),
    }
