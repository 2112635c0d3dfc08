"""The simulated humans, h1 and h2: their decisions, as documented formulas.

h1 (receives blocks from the robot, passes them to h2)
    Every handover, h1 drops the block with probability

        p_drop = drop_switch  if the color differs from the previous handover's color
                 drop_repeat  otherwise (same color, or the episode's first handover)

    so the state the robot creates (which color it handed over last) changes
    h1's error rate. A dropped block falls back onto the robot's side of the
    table and must be picked up again. Profiles are drawn per task from a
    bivariate normal in logit space with a negative correlation: an h1 who is
    clumsy when the color changes tends to be steady when it repeats, and vice
    versa, so the best interleaving of colors depends on the (hidden) profile.

h2 (takes blocks from h1 and builds its sub-goals, one at a time, in its order)
    A block fits if the sub-goal h2 is working on still has an open need that
    allows its color. h2 puts it into the most constrained such need (fewest
    allowed colors, then the first listed), and only if the rest of the
    structure can still be completed from the blocks left. A block that does not
    fit is refused: h1 puts it back on the robot's side of the table.

One uniform number in [0, 1) is drawn for every step of an episode when the
episode starts (`draw_episode_uniforms`), from the humans' own generator, so
that a physics body that consumes randomness of its own never shifts them.
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.tasks.spec import H1Profile

NO_COLOR = -1


def drop_probability(profile: H1Profile, color: int, last_color: int) -> float:
    """h1's probability of dropping a block of `color` right after `last_color`."""
    switched = last_color != NO_COLOR and color != last_color
    return profile.drop_switch if switched else profile.drop_repeat


def h1_drops(profile: H1Profile, color: int, last_color: int, uniform: float) -> bool:
    return uniform < drop_probability(profile, color, last_color)


def h2_choose_need(remaining: list[int], need_masks: list[int], color: int) -> int:
    """Index of the open need of the current sub-goal that takes `color`, or -1.

    `need_masks[k]` is a bit mask of the colors need k allows. The most
    constrained need wins (fewest colors), ties go to the first listed.
    """
    best, best_width = -1, 99
    bit = 1 << color
    for k, mask in enumerate(need_masks):
        if remaining[k] > 0 and mask & bit:
            width = mask.bit_count()
            if width < best_width:
                best, best_width = k, width
    return best


def draw_episode_uniforms(rng: np.random.Generator, horizon: int) -> np.ndarray:
    """The humans' random numbers for one episode: one per step."""
    return rng.random(horizon)
