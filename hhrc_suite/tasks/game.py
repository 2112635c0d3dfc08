"""The rules of the game: one pure-Python core that every body executes.

A `Game` holds the state of one episode of one task. The robot's action is a
color: "hand over a block of this color". `step` resolves what the humans do
(see `humans.py`), returns Eq. (1)'s reward and an `Event` that a physics body
acts out (place on the structure, refuse and put back, drop).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hhrc_suite.tasks import humans
from hhrc_suite.tasks.reward import step_reward
from hhrc_suite.tasks.spec import COLOR_INDEX, COLOR_NAMES, MAX_COLORS, H1Profile, TaskSpec, max_assignable

# What happened to the block handed over in a step (NONE: no handover, a wait or an idle step).
NONE, PLACED, REFUSED, DROPPED, MISPASSED = 0, 1, 2, 3, 4
OUTCOME_NAMES = ("none", "placed", "refused", "dropped", "mispassed")
WAIT = MAX_COLORS  # the robot's action "wait a step" (ids 0..7 are the colors)
N_ACTIONS = MAX_COLORS + 1


class IllegalActionError(ValueError):
    """The robot chose a color that is not on its side of the table."""


@dataclass(frozen=True)
class Event:
    """What the humans did with the block handed over in the step that ended at `t`."""

    t: int
    color: int
    outcome: int  # PLACED, REFUSED, DROPPED, MISPASSED, or NONE (wait / idle)
    subgoal: int = -1  # slot (index into spec.subgoals) the block went to, if PLACED
    need: int = -1  # need within that sub-goal, if PLACED
    build_slot: int = -1  # running index of the block in the structure (0..), if PLACED
    completed_subgoal: bool = False
    hesitated: bool = False  # h1 held the block a step before passing it (then PLACED or REFUSED)
    steps: int = 1  # time steps the handover took (2 for a hesitation or a mis-pass)

    @property
    def color_name(self) -> str:
        return COLOR_NAMES[self.color] if 0 <= self.color < MAX_COLORS else ("wait" if self.color == WAIT else "none")

    @property
    def outcome_name(self) -> str:
        return OUTCOME_NAMES[self.outcome]


@dataclass(frozen=True)
class Decision:
    """The humans' random choices for one handover (see `humans.py`); `Game.branches` lists them."""

    drop: bool = False
    mispass: bool = False
    hesitate: bool = False
    dislike: bool = False


_DROP, _MISPASS = Decision(drop=True), Decision(mispass=True)
_DECISIONS = {(h, d): Decision(hesitate=h, dislike=d) for h in (False, True) for d in (False, True)}
_new = object.__new__


def _event(t, color, outcome, subgoal=-1, need=-1, build_slot=-1, completed=False, hesitated=False, steps=1) -> Event:
    """`Event(...)` without the frozen dataclass's per-field `object.__setattr__` (3x cheaper; a step makes one)."""
    event = _new(Event)
    event.__dict__.update(t=t, color=color, outcome=outcome, subgoal=subgoal, need=need, build_slot=build_slot,
                          completed_subgoal=completed, hesitated=hesitated, steps=steps)
    return event


def is_generous(spec: TaskSpec) -> bool:
    """True if no order of valid placements can make the structure unfinishable.

    That holds when every color has at least as many blocks as all needs that
    allow it ask for together: then h2's feasibility check can never refuse a
    fitting block, and bodies that skip the check (the batched one) agree.
    """
    demand: dict[str, int] = {}
    for sg in spec.subgoals:
        for nd in sg.needs:
            for color in nd.colors:
                demand[color] = demand.get(color, 0) + nd.count
    # A color that a need allows but that has no blocks adds no demand problem.
    return all(n >= demand.get(color, 0) for color, n in spec.blocks.items())


class Game:
    """One episode of one task. `profile` must be set (see `TaskSpec.h1`).

    `order` (names or indices) overrides the order h2 follows this episode, for planners that ask
    "what if h2 follows this order"; by default h2 draws it (`humans.py`, loyalty).
    Public "what if" API for planners: `key()` (hashable state that fixes the future),
    `copy()`, `branches(action)` (the humans' possible decisions with their probabilities) and
    `resolve(action, decision)` (apply one); `step` is `resolve` with decisions drawn from the
    episode's uniforms.
    """

    def __init__(self, spec: TaskSpec, profile: H1Profile, uniforms: np.ndarray, order=None, extra=None):
        """`extra`, if given, must be `humans.extra_uniforms(uniforms)` as 4 lists (a body that derives many
        episodes' numbers at once passes them); by default they are derived here."""
        if profile is None:
            raise ValueError("h1 profile: a Game needs one; sample it with TaskDistribution.sample_profile")
        if len(uniforms) < spec.horizon:
            raise ValueError(f"uniforms: need one per step ({spec.horizon}), got {len(uniforms)}")
        self.spec = spec
        self.profile = profile
        self.h2 = spec.h2
        self.pool = [0] * MAX_COLORS
        for color, n in spec.blocks.items():
            self.pool[COLOR_INDEX[color]] = n
        uniforms = np.asarray(uniforms, dtype=np.float64)
        self._uniforms = uniforms.tolist()
        self._legacy = profile.is_legacy and spec.h2 is None
        # plain lists and rate tables: a step reads them a few times
        if self._legacy:
            self._extra = None
        elif extra is None:
            self._extra = humans.extra_uniforms(uniforms[: spec.horizon]).tolist()
        else:
            if len(extra) != 4 or min(map(len, extra)) < spec.horizon:
                raise ValueError(f"extra: need 4 rows of at least {spec.horizon} numbers (humans.extra_uniforms)")
            self._extra = extra
        self.order = self._episode_order(order)
        # colors in play only fall during an episode: the table stops at the start's count
        self._p_mis = humans.mispass_table(profile, MAX_COLORS - self.pool.count(0))
        self._p_hes = humans.hesitate_table(profile)
        self._need_masks = [sg.need_masks for sg in spec.subgoals]
        self._dislike = humans.dislike_table(spec.h2, COLOR_NAMES)
        self._check_feasibility = not is_generous(spec)
        self._mask = np.array([n > 0 for n in self.pool] + [True], dtype=bool)  # kept in step with pool
        self.remaining = [[nd.count for nd in sg.needs] for sg in spec.subgoals]
        self.done = [False] * len(spec.subgoals)
        self.position = 0  # how many sub-goals of h2's order are done
        self.k_start = 0  # k_i of the current sub-goal
        self.t = 0
        self.last_color = humans.NO_COLOR
        self.last_outcome = NONE
        self.fatigue = 0  # handovers since the robot last waited (capped)
        # Colors h2 refused since its current sub-goal began: the robot saw them come back.
        self.refused = [False] * MAX_COLORS
        self.placed_blocks = 0
        self.events: list[Event] = []

    def _episode_order(self, order) -> tuple[int, ...]:
        index = self.spec.subgoal_index if order is not None or self.spec.h2 is not None else None
        if order is not None:
            order = tuple(index[o] if isinstance(o, str) else int(o) for o in order)
            if sorted(order) != list(range(len(self.spec.subgoals))):
                raise ValueError(f"order: must be a permutation of the sub-goals, got {order}")
            return order
        h2 = self.spec.h2
        if h2 is not None and self._extra[humans.ORDER_COIN][0] >= h2.loyalty:
            return tuple(index[name] for name in h2.alt_order)
        return self.spec.order_indices

    # ---- queries ----------------------------------------------------------------------
    @property
    def current_slot(self) -> int:
        """Index into spec.subgoals of the sub-goal h2 works on (-1 when all are done)."""
        return self.order[self.position] if self.position < len(self.order) else -1

    @property
    def finished(self) -> bool:
        return self.position >= len(self.order)

    @property
    def over(self) -> bool:
        return self.finished or self.t >= self.spec.horizon

    def legal_mask(self) -> np.ndarray:
        """Actions the robot may take: colors with a block on its side of the table, and WAIT."""
        return self._mask.copy()

    def fits(self, color: int) -> bool:
        """Would h2 place a block of `color` now (ignoring h1's mistakes and h2's dislikes)?"""
        return self.place_target(color) >= 0

    def key(self) -> tuple:
        """The state that fixes the rest of the episode's dynamics (hashable, for memoised planners).

        (pool, remaining needs flattened in spec order, position, k_start, t, last color, fatigue).
        Refusal flags and the event log are left out (only the observation reads them); fatigue and
        the last color are 0 / -1 where this h1 ignores them. `planner.Rules` steps these tuples.
        """
        p = self.profile
        last = self.last_color if p.drop_repeat != p.drop_switch else humans.NO_COLOR
        fatigue = self.fatigue if (p.hesitate and p.fatigue) else 0
        return (tuple(self.pool), tuple(n for r in self.remaining for n in r), self.position, self.k_start,
                self.t, last, fatigue)

    def copy(self) -> "Game":
        """An independent game in the same state (same episode numbers and order); the event log is shared up to now."""
        new = object.__new__(Game)
        new.__dict__.update(self.__dict__)
        new.pool, new.remaining, new.done = list(self.pool), [list(r) for r in self.remaining], list(self.done)
        new.refused, new.events, new._mask = list(self.refused), list(self.events), self._mask.copy()
        return new

    def fork(self) -> "Game":
        """`copy()` with an empty event log: what a planner steps through "what if" branches."""
        new = object.__new__(Game)
        new.__dict__.update(self.__dict__)
        new.pool, new.remaining, new.done = list(self.pool), [list(r) for r in self.remaining], list(self.done)
        new.refused, new.events, new._mask = list(self.refused), [], self._mask.copy()
        return new

    def colors_in_play(self) -> int:
        """Colors with a block on the robot's side (h1's mis-pass rate grows with it)."""
        return MAX_COLORS - self.pool.count(0)  # counts are never negative

    def waiting_matters(self) -> bool:
        """Whether WAIT can ever help: only where h1's hesitations grow with fatigue."""
        return bool(self.profile.hesitate and self.profile.fatigue > 0)

    # ---- the rules ----------------------------------------------------------------------
    def place_target(self, color: int) -> int:
        """The need of h2's current sub-goal a block of `color` would go into, or -1 (refused)."""
        slot = self.current_slot
        if slot < 0:
            return -1
        remaining = self.remaining[slot]
        k = humans.h2_choose_need(remaining, self._need_masks[slot], color)
        if k < 0 or not self._check_feasibility:
            return k
        # Non-generous task: h2 only takes the block if the rest stays buildable.
        candidates = [k] + [
            j for j, m in enumerate(self._need_masks[slot]) if j != k and remaining[j] > 0 and m & (1 << color)
        ]
        for j in candidates:
            if self._still_buildable(color, slot, j):
                return j
        return -1

    def _still_buildable(self, color: int, slot: int, need: int) -> bool:
        supply = {COLOR_NAMES[c]: n for c, n in enumerate(self.pool)}
        supply[COLOR_NAMES[color]] -= 1
        open_needs = []
        for s, sg in enumerate(self.spec.subgoals):
            if self.done[s]:
                continue
            for j, nd in enumerate(sg.needs):
                left = self.remaining[s][j] - (1 if (s, j) == (slot, need) else 0)
                if left > 0:
                    open_needs.append((nd.colors, left))
        return max_assignable(supply, open_needs) == sum(n for _, n in open_needs)

    def _charge(self, steps: int) -> float:
        """Advance time by `steps` (cut at the horizon); Eq. (1) summed over them.

        sum_{j=1..n} -(t0 + j - k) / i = -(n (t0 - k) + n (n + 1) / 2) / i, in that form in every body
        (so the batched one's floats agree bit for bit).
        """
        n = min(steps, self.spec.horizon - self.t)
        reward = -(n * (self.t - self.k_start) + n * (n + 1) // 2) / (self.position + 1)
        self.t += n
        return reward

    def idle(self, color: int = -1) -> tuple[float, Event]:
        """A step in which no block moves (the robot reached for a color it lacks).

        Time still runs, so Eq. (1) still charges the step; nothing else changes.
        """
        if self.over:
            raise RuntimeError("idle: the episode is over; reset first")
        reward = self._charge(1)
        event = _event(self.t, color, NONE)
        self.events.append(event)
        return reward, event

    def wait(self) -> tuple[float, Event]:
        """The robot waits a step: nothing is handed over and h1 rests (fatigue back to 0)."""
        reward, _ = self.idle(WAIT)
        self.fatigue = 0
        return reward, self.events[-1]

    def _check_handover(self, color: int) -> None:
        if self.position >= len(self.order) or self.t >= self.spec.horizon:  # self.over, inlined
            raise RuntimeError("step: the episode is over; reset first")
        if not (0 <= color < MAX_COLORS) or self.pool[color] <= 0:
            legal = [COLOR_NAMES[c] for c in range(MAX_COLORS) if self.pool[c] > 0] + ["wait"]
            name = COLOR_NAMES[color] if 0 <= color < MAX_COLORS else repr(color)
            raise IllegalActionError(f"action: no {name} block on the robot's side (legal: {legal})")

    def branches(self, action: int) -> list[tuple[float, Decision]]:
        """The humans' possible decisions for `action` now, with their probabilities (summing to 1)."""
        if action == WAIT:
            return [(1.0, Decision())]
        self._check_handover(action)
        p = self.profile
        p_drop = humans.drop_probability(p, action, self.last_color)
        p_mis = self._p_mis[self.colors_in_play()]
        p_hes = self._p_hes[self.fatigue]
        p_dis = self._dislike[action] if self.place_target(action) >= 0 else 0.0
        out = [(p_drop, Decision(drop=True)), ((1 - p_drop) * p_mis, Decision(mispass=True))]
        rest = (1 - p_drop) * (1 - p_mis)
        for hes, ph in ((False, 1 - p_hes), (True, p_hes)):
            for dis, pd in ((False, 1 - p_dis), (True, p_dis)):
                out.append((rest * ph * pd, Decision(hesitate=hes, dislike=dis)))
        return [(prob, d) for prob, d in out if prob > 0.0]

    def _draw(self, color: int) -> Decision:
        """The decision this episode's numbers make at the current step (legacy tasks: the drop test only)."""
        t, last, p = self.t, self.last_color, self.profile
        # humans.h1_drops, inlined: drop_switch after another color, else drop_repeat
        if self._uniforms[t] < (p.drop_switch if last != humans.NO_COLOR and color != last else p.drop_repeat):
            return _DROP
        if self._legacy:
            return _DECISIONS[False, False]
        x = self._extra
        if x[humans.MISPASS_U][t] < self._p_mis[MAX_COLORS - self.pool.count(0)]:
            return _MISPASS
        hesitate = x[humans.HESITATE_U][t] < self._p_hes[self.fatigue]
        dislike = x[humans.DISLIKE_U][t] < self._dislike[color]
        return _DECISIONS[hesitate, dislike]

    def step(self, action: int) -> tuple[float, Event]:
        """Hand over a block of color `action` (or WAIT); return Eq. (1)'s reward and what happened."""
        if action == WAIT:
            return self.wait()
        if not (0 <= action < MAX_COLORS and self.pool[action] > 0) or (
            self.position >= len(self.order) or self.t >= self.spec.horizon  # self.over, inlined
        ):
            self._check_handover(action)  # raises, naming the problem
        return self._apply(action, self._draw(action))

    def resolve(self, action: int, decision: Decision) -> tuple[float, Event]:
        """Apply `action` with the humans' `decision` (one of `branches(action)`); return reward and event."""
        if action == WAIT:
            return self.wait()
        self._check_handover(action)
        return self._apply(action, decision)

    def _apply(self, color: int, decision: Decision) -> tuple[float, Event]:
        self.fatigue = min(self.fatigue + 1, humans.FATIGUE_CAP)
        if decision.drop:
            event = _event(self.t + 1, color, DROPPED)
            reward = self._charge(1)
        elif decision.mispass:
            t0 = self.t
            reward = self._charge(2)
            event = _event(self.t, color, MISPASSED, steps=self.t - t0)
        else:
            t0 = self.t
            reward = self._charge(2 if decision.hesitate else 1)
            event = self._hand_to_h2(color, decision, self.t - t0)
        self.last_color = color
        self.last_outcome = event.outcome
        self.events.append(event)
        return reward, event

    def _hand_to_h2(self, color: int, decision: Decision, steps: int) -> Event:
        need = self.place_target(color)
        if need < 0 or decision.dislike:
            self.refused[color] = True
            return _event(self.t, color, REFUSED, hesitated=decision.hesitate, steps=steps)
        slot = self.current_slot
        self.pool[color] -= 1
        self._mask[color] = self.pool[color] > 0
        self.remaining[slot][need] -= 1
        completed = not any(self.remaining[slot])
        event = _event(self.t, color, PLACED, slot, need, self.placed_blocks, completed, decision.hesitate, steps)
        self.placed_blocks += 1
        if completed:
            self.done[slot] = True
            self.position += 1
            self.k_start = self.t
            self.refused = [False] * MAX_COLORS
        return event
