"""The simulated humans, h1 and h2: their decisions, as documented formulas.

Notation: sigma(x) = 1 / (1 + exp(-x)), logit(p) = log(p / (1 - p)). A probability field
that is 0 switches its mistake off entirely (no logit is taken).

h1 (receives blocks from the robot, passes them to h2). Every handover of a block of color c
is resolved in this order, each test with its own uniform number u:

    1. drop      p_drop = drop_switch  if c differs from the previous handover's color
                          drop_repeat  otherwise (same color, or the episode's first handover)
       The block falls back onto the robot's side. Costs 1 step.
    2. mis-pass  p_mis  = sigma(logit(mispass) + confusion * (n_in_play - 1))
       n_in_play = number of colors with a block on the robot's side (this block's color included):
       the more colors the robot keeps in play, the more h1 confuses where a block goes; the robot
       lowers it by using colors up rather than spreading over them. h1 sets the block where h2
       did not want it; h2 takes it off and hands it back. The block returns to the robot's side.
       Costs 2 steps.
    3. hesitate  p_hes  = sigma(logit(hesitate) + fatigue * f),  f = min(handovers since the robot
       last waited, FATIGUE_CAP). h1 holds the block a step before passing it. Costs 2 steps; the
       block then goes to h2 as in 4.
    4. h2 places the block, or refuses it (it does not fit, or h2 dislikes its color, see below).
       Costs 1 step (plus the hesitation's).

    After a handover, f grows by one (up to FATIGUE_CAP). The robot's WAIT action (id 8, after the
    colors) hands nothing over, costs 1 step and sets f = 0. A 2-step handover that starts on the
    last step of the horizon costs only that step (it is cut at the horizon).

    So the state the robot creates changes each rate: whether it switches color (drop), how many
    colors it keeps in play (mis-pass), and how fast it hands over (hesitation).
    Profiles are drawn per task from a multivariate normal with a full covariance over
    (logit drop_repeat, logit drop_switch, logit hesitate, fatigue, logit mispass, confusion)
    (see `TaskDistribution`). A legacy profile (hesitate = mispass = 0) only drops.

h2 (takes blocks from h1 and builds its sub-goals, one at a time, in its order)
    At the start of an episode h2 follows `order` with probability `h2.loyalty`, else
    `h2.alt_order` (one coin per episode). A block fits if the sub-goal h2 is working on still has
    an open need that allows its color. h2 puts it into the most constrained such need (fewest
    allowed colors, then the first listed), and only if the rest of the structure can still be
    completed from the blocks left. A fitting block of a color in `h2.disliked` is refused with
    probability `h2.pickiness`. A block that does not fit is refused. A refused block goes back
    to the robot's side of the table.

Randomness: one uniform number in [0, 1) per step is drawn when an episode starts
(`draw_episode_uniforms`, from the humans' own generator, exactly as before the new humans:
so legacy tasks consume randomness the same way). The new mistakes' numbers (`extra_uniforms`)
are a fixed hash of those numbers' bits, so no body draws anything more.
"""

from __future__ import annotations

import math

import numpy as np

from hhrc_suite.tasks.spec import H1Profile, H2Traits

NO_COLOR = -1
FATIGUE_CAP = 4
# rows of extra_uniforms: the mis-pass, hesitation and dislike tests of each step; [ORDER_COIN, 0] h2's order coin
MISPASS_U, HESITATE_U, DISLIKE_U, ORDER_COIN = range(4)


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x)) if x > -500 else 0.0


def _logit(p: float) -> float:
    return math.log(p) - math.log1p(-p)


def drop_probability(profile: H1Profile, color: int, last_color: int) -> float:
    """h1's probability of dropping a block of `color` right after `last_color`."""
    switched = last_color != NO_COLOR and color != last_color
    return profile.drop_switch if switched else profile.drop_repeat


def h1_drops(profile: H1Profile, color: int, last_color: int, uniform: float) -> bool:
    return uniform < drop_probability(profile, color, last_color)


def mispass_probability(profile: H1Profile, n_in_play: int) -> float:
    """Probability of a mis-pass when `n_in_play` colors have a block on the robot's side."""
    if profile.mispass == 0.0:
        return 0.0
    return _sigmoid(_logit(profile.mispass) + profile.confusion * (n_in_play - 1))


def hesitate_probability(profile: H1Profile, fatigue: int) -> float:
    """Probability of a hesitation after `fatigue` handovers since the robot last waited."""
    if profile.hesitate == 0.0:
        return 0.0
    return _sigmoid(_logit(profile.hesitate) + profile.fatigue * min(fatigue, FATIGUE_CAP))


def dislike_probability(traits: H2Traits | None, color_name: str) -> float:
    """Probability that h2 refuses a fitting block of this color."""
    if traits is None or color_name not in traits.disliked:
        return 0.0
    return float(traits.pickiness)


def mispass_table(profile: H1Profile, max_in_play: int) -> list[float]:
    """`mispass_probability(profile, n)` for n = 0..max_in_play (the same floats: the logit is taken once)."""
    if profile.mispass == 0.0:
        return [0.0] * (max_in_play + 1)
    base, rate = _logit(profile.mispass), profile.confusion
    return [_sigmoid(base + rate * (n - 1)) for n in range(max_in_play + 1)]


def hesitate_table(profile: H1Profile) -> list[float]:
    """`hesitate_probability(profile, f)` for f = 0..FATIGUE_CAP."""
    if profile.hesitate == 0.0:
        return [0.0] * (FATIGUE_CAP + 1)
    base, rate = _logit(profile.hesitate), profile.fatigue
    return [_sigmoid(base + rate * f) for f in range(FATIGUE_CAP + 1)]


def dislike_table(traits: H2Traits | None, color_names) -> list[float]:
    """`dislike_probability(traits, c)` for each color name of `color_names`."""
    if traits is None or not traits.disliked:
        return [0.0] * len(color_names)
    return [dislike_probability(traits, c) for c in color_names]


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


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1, _M2 = np.uint64(0xBF58476D1CE4E5B9), np.uint64(0x94D049BB133111EB)
_OFFSETS = _GOLDEN * np.arange(1, 5, dtype=np.uint64)[:, None]  # (j + 1) * golden, one row per j
_S30, _S27, _S31, _S11 = (np.uint64(k) for k in (30, 27, 31, 11))


def extra_uniforms(uniforms: np.ndarray) -> np.ndarray:
    """(..., 4, H) further numbers in [0, 1) for the new mistakes and h2's order coin, from `uniforms` (..., H).

    Row j at step t is SplitMix64's finaliser applied to the bits of uniforms[t] plus (j + 1) times
    the golden-ratio constant: a fixed function of the episode's numbers (so no body draws more),
    vectorised over any leading axes (the batched body derives all its slots at once).
    """
    bits = np.ascontiguousarray(uniforms, dtype=np.float64).view(np.uint64)
    z = bits[..., None, :] + _OFFSETS
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    z = z ^ (z >> _S31)
    return (z >> _S11).astype(np.float64) * (1.0 / (1 << 53))


class EpisodeNumbers:
    """The humans' numbers of successive episodes from one generator, drawn in blocks.

    `take(horizon)` returns what `draw_episode_uniforms(rng, horizon)` would (rng.random(a) then
    rng.random(b) give the numbers of rng.random(a + b)) and their `extra_uniforms` as 4 lists, derived
    once per block (elementwise, so the same floats): a reset then makes no numpy call. The generator
    runs ahead of the episodes by up to a block; blocks double from 64 to 4096 numbers.
    """

    def __init__(self, rng: np.random.Generator):
        self.rng = rng
        self._u = np.empty(0)
        self._extra: list[list[float]] = [[], [], [], []]
        self._next = 0
        self._block = 64

    def take(self, horizon: int) -> tuple[np.ndarray, list[list[float]]]:
        i = self._next
        if i + horizon > len(self._u):
            fresh = self.rng.random(max(self._block, horizon))
            self._block = min(2 * self._block, 4096)
            self._u = np.concatenate([self._u[i:], fresh])
            self._extra = extra_uniforms(self._u).tolist()
            i = 0
        self._next = j = i + horizon
        return self._u[i:j], [row[i:j] for row in self._extra]
