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

# What happened to the block handed over in a step.
NONE, PLACED, REFUSED, DROPPED = 0, 1, 2, 3
OUTCOME_NAMES = ("none", "placed", "refused", "dropped")


class IllegalActionError(ValueError):
    """The robot chose a color that is not on its side of the table."""


@dataclass(frozen=True)
class Event:
    """What the humans did with the block handed over at step `t`."""

    t: int
    color: int
    outcome: int  # PLACED, REFUSED or DROPPED
    subgoal: int = -1  # slot (index into spec.subgoals) the block went to, if PLACED
    need: int = -1  # need within that sub-goal, if PLACED
    build_slot: int = -1  # running index of the block in the structure (0..), if PLACED
    completed_subgoal: bool = False

    @property
    def color_name(self) -> str:
        return COLOR_NAMES[self.color]

    @property
    def outcome_name(self) -> str:
        return OUTCOME_NAMES[self.outcome]


def is_generous(spec: TaskSpec) -> bool:
    """True if no order of valid placements can make the structure unfinishable.

    That holds when every color has at least as many blocks as all needs that
    allow it ask for together: then h2's feasibility check can never refuse a
    fitting block, and bodies that skip the check (the batched one) agree.
    """
    for color, n in spec.blocks.items():
        demand = sum(nd.count for sg in spec.subgoals for nd in sg.needs if color in nd.colors)
        if n < demand:
            return False
    # A color that a need allows but that has no blocks adds no demand problem.
    return True


class Game:
    """One episode of one task. `profile` must be set (see `TaskSpec.h1`)."""

    def __init__(self, spec: TaskSpec, profile: H1Profile, uniforms: np.ndarray):
        if profile is None:
            raise ValueError("h1 profile: a Game needs one; sample it with TaskDistribution.sample_profile")
        if len(uniforms) < spec.horizon:
            raise ValueError(f"uniforms: need one per step ({spec.horizon}), got {len(uniforms)}")
        self.spec = spec
        self.profile = profile
        self._uniforms = [float(u) for u in uniforms]
        self._order = spec.order_indices
        self._need_masks = [
            [sum(1 << COLOR_INDEX[c] for c in nd.colors) for nd in sg.needs] for sg in spec.subgoals
        ]
        self._check_feasibility = not is_generous(spec)
        self.pool = [0] * MAX_COLORS
        for color, n in spec.blocks.items():
            self.pool[COLOR_INDEX[color]] = n
        self._mask = np.array([n > 0 for n in self.pool], dtype=bool)  # kept in step with pool
        self.remaining = [[nd.count for nd in sg.needs] for sg in spec.subgoals]
        self.done = [False] * len(spec.subgoals)
        self.position = 0  # how many sub-goals of h2's order are done
        self.k_start = 0  # k_i of the current sub-goal
        self.t = 0
        self.last_color = humans.NO_COLOR
        self.last_outcome = NONE
        # Colors h2 refused since its current sub-goal began: the robot saw them come back.
        self.refused = [False] * MAX_COLORS
        self.placed_blocks = 0
        self.events: list[Event] = []

    # ---- queries ----------------------------------------------------------------------
    @property
    def current_slot(self) -> int:
        """Index into spec.subgoals of the sub-goal h2 works on (-1 when all are done)."""
        return self._order[self.position] if self.position < len(self._order) else -1

    @property
    def finished(self) -> bool:
        return self.position >= len(self._order)

    @property
    def over(self) -> bool:
        return self.finished or self.t >= self.spec.horizon

    def legal_mask(self) -> np.ndarray:
        """Colors the robot may hand over: those with a block on its side of the table."""
        return self._mask.copy()

    def fits(self, color: int) -> bool:
        """Would h2 place a block of `color` now (ignoring h1 dropping it)?"""
        return self._place_target(color) >= 0

    # ---- the rules ----------------------------------------------------------------------
    def _place_target(self, color: int) -> int:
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

    def idle(self, color: int = -1) -> tuple[float, Event]:
        """A step in which no block moves (the robot reached for a color it lacks).

        Time still runs, so Eq. (1) still charges the step; nothing else changes.
        """
        if self.over:
            raise RuntimeError("idle: the episode is over; reset first")
        self.t += 1
        reward = step_reward(self.t, self.k_start, self.position + 1)
        event = Event(self.t, color, NONE)
        self.events.append(event)
        return reward, event

    def step(self, color: int) -> tuple[float, Event]:
        """Hand over a block of `color`; return Eq. (1)'s reward and what happened."""
        if self.over:
            raise RuntimeError("step: the episode is over; reset first")
        if not (0 <= color < MAX_COLORS) or self.pool[color] <= 0:
            legal = [COLOR_NAMES[c] for c in range(MAX_COLORS) if self.pool[c] > 0]
            name = COLOR_NAMES[color] if 0 <= color < MAX_COLORS else repr(color)
            raise IllegalActionError(f"action: no {name} block on the robot's side (legal: {legal})")
        self.t += 1
        i = self.position + 1
        reward = step_reward(self.t, self.k_start, i)
        uniform = self._uniforms[self.t - 1]
        if humans.h1_drops(self.profile, color, self.last_color, uniform):
            event = Event(self.t, color, DROPPED)
        else:
            need = self._place_target(color)
            if need < 0:
                event = Event(self.t, color, REFUSED)
                self.refused[color] = True
            else:
                slot = self.current_slot
                self.pool[color] -= 1
                self._mask[color] = self.pool[color] > 0
                self.remaining[slot][need] -= 1
                completed = not any(self.remaining[slot])
                event = Event(self.t, color, PLACED, slot, need, self.placed_blocks, completed)
                self.placed_blocks += 1
                if completed:
                    self.done[slot] = True
                    self.position += 1
                    self.k_start = self.t
                    self.refused = [False] * MAX_COLORS
        self.last_color = color
        self.last_outcome = event.outcome
        self.events.append(event)
        return reward, event
