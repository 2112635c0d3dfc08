"""Random tasks, their humans, and the train / validation / test regions.

Every difference the paper lists varies from task to task: which colors and how
many blocks, how many sub-goals, h2's order of them, and what each requires.

h1's profile (see `humans.py`): the vector
    z = (logit drop_repeat, logit drop_switch, logit hesitate, fatigue, logit mispass, confusion)
is drawn from N(profile_mean, D R D) with D = diag(profile_std) and the full correlation matrix
R = profile_corr; probabilities are clipped into `profile_clip` after the logistic, the two
rates into `rate_clip`.

h2's traits: `alt_order` a uniformly random other order, loyalty ~ U(loyalty_range), and with
probability `dislike_prob` one disliked color (drawn among the colors of needs that allow two or
more, where the robot has a choice) with pickiness ~ U(pickiness_range).

Regions, by h1's switch aversion a = z[1] - z[0] and fatigue rate z[3]:
    train       a <= bands[0]           and fatigue <= fatigue_train_max
    validation  bands[0] < a <= bands[1] and fatigue <= fatigue_train_max
    test        a > bands[1]            and fatigue <= fatigue_train_max   (meta region "test")
                or fatigue > fatigue_train_max, any a                     (meta region "test-extrapolation":
                outside the training support along the fatigue axis)
With `aversion_magnitude` the bands bound |a| instead of a: every region then holds h1s who drop
less on repeats and h1s who drop less on switches, and only the strength of the preference moves
(`TaskDistribution.named("hidden-aversion")`).
`sample(rng, split)` takes "train", "validation", "test" ("heldout" is a name for "test") and
rejects profiles until one falls in the region. The structure is drawn as in training: what is
new in validation and test is the human. Where repeats are safer (large a) and where waiting
pays (large fatigue) the best behaviour differs from most training tasks'.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
from dataclasses import dataclass, field, replace

import numpy as np

from hhrc_suite.tasks.spec import (
    COLOR_NAMES,
    MAX_BLOCKS_PER_COLOR,
    MAX_SUBGOALS,
    RATE_BOUND,
    H1Profile,
    H2Traits,
    Need,
    Subgoal,
    TaskSpec,
    prevalidated,
)

SPLITS = ("train", "validation", "test", "heldout")
SPLIT_ALIASES = {"heldout": "test"}
SUBGOAL_NAMES = ("base", "wall", "arch", "roof", "tower", "bridge", "gate", "spire")
H1_DIMS = ("drop_repeat", "drop_switch", "hesitate", "fatigue", "mispass", "confusion")
_PROB_DIMS = (0, 1, 2, 4)


def _logit(p: float) -> float:
    return float(np.log(p) - np.log1p(-p))


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _mvn_factors(mean, std, corr) -> tuple[np.ndarray, np.ndarray]:
    """Cholesky factor of diag(std) corr diag(std) and the mean, as read-only arrays."""
    d = np.diag(np.asarray(std, dtype=float))
    chol = np.linalg.cholesky(d @ np.asarray(corr, dtype=float) @ d)
    mean = np.array(mean, dtype=float)
    chol.flags.writeable = mean.flags.writeable = False
    return chol, mean


# A sampler builds the same few sub-goals again and again: each is made (and its repr, which names the
# task, taken) once. Frozen dataclasses, so sharing them between tasks is safe.
_SUBGOALS: dict = {}
_MEMO_MAX = 100_000  # entries; past it the memo starts again (only speed depends on it)


def _subgoal(name: str, needs: tuple) -> tuple:
    """(Subgoal, its repr, its size) of `needs`, a tuple of (colors, count) pairs."""
    key = (name, needs)
    hit = _SUBGOALS.get(key)
    if hit is None:
        if len(_SUBGOALS) > _MEMO_MAX:
            _SUBGOALS.clear()
        sg = Subgoal(name, tuple(Need(colors, count) for colors, count in needs))
        hit = _SUBGOALS[key] = (sg, repr(sg), sg.size)
    return hit


@functools.lru_cache(maxsize=None)
def _permutations(n: int) -> tuple:
    return tuple(itertools.permutations(range(n)))




# Candidate distributions (measured on validation only; docs/game.md, benchmarks/results/context_candidates.json).
# "hidden-aversion": always 4 sub-goals without shared colors and a tight horizon (c4), h1's drop logits spread
# wider (sd 1.5, correlation -0.8) and regions by |switch aversion|, so every region mixes h1s who drop less on
# repeats with h1s who drop less on switches.
_CORR_08 = (
    (1.0, -0.8, 0.2, 0.0, 0.2, 0.0),
    (-0.8, 1.0, 0.0, 0.1, 0.3, 0.1),
    (0.2, 0.0, 1.0, -0.3, 0.2, 0.0),
    (0.0, 0.1, -0.3, 1.0, 0.0, 0.2),
    (0.2, 0.3, 0.2, 0.0, 1.0, -0.3),
    (0.0, 0.1, 0.0, 0.2, -0.3, 1.0),
)
NAMED = {
    "hidden-aversion": dict(min_subgoals=4, share_prob=0.0, horizon_extra=0, aversion_magnitude=True,
                            bands=(1.5, 3.0), profile_std=(1.5, 1.5, 0.5, 0.3, 0.5, 0.15), profile_corr=_CORR_08),
}
# Its variants (2026-12-23): the context-free policies must lose more to the sign they do not follow.
# "hidden-aversion-strong": validation |a| in (2.0, 3.5] (a stronger preference, either sign);
# "hidden-aversion-drops": both drop logits' mean -1.0 (more drops on the side h1 dislikes).
NAMED["hidden-aversion-strong"] = {**NAMED["hidden-aversion"], "bands": (2.0, 3.5)}
NAMED["hidden-aversion-drops"] = {**NAMED["hidden-aversion"], "profile_mean": (-1.0, -1.0, -2.8, 0.45, -3.4, 0.15)}
# "hidden-aversion-drops-hesitant": and hesitation's logit mean -2.0, sd 1.0: a rarer event of h1's, learned over
# several episodes, whose rate (with fatigue) decides when WAIT pays.
NAMED["hidden-aversion-drops-hesitant"] = {**NAMED["hidden-aversion-drops"],
                                           "profile_mean": (-1.0, -1.0, -2.0, 0.45, -3.4, 0.15),
                                           "profile_std": (1.5, 1.5, 1.0, 0.3, 0.5, 0.15)}
# 2026-12-24 (validation only; docs/game.md): what accumulates over episodes is h2's pair of orders, most when
# h2 follows either about as often. "hidden-aversion-fickle": -drops-hesitant with loyalty ~ U(0.45, 0.6)
# (was U(0.5, 0.75)); the same draws as -drops-hesitant (a uniform either way), so the same tasks but h2's
# loyalty. "-fickle-lenient": and pickiness ~ U(0.35, 0.65) (a disliked color is refused about half the time,
# so learning it takes more than one episode).
NAMED["hidden-aversion-fickle"] = {**NAMED["hidden-aversion-drops-hesitant"], "loyalty_range": (0.45, 0.6)}
NAMED["hidden-aversion-fickle-lenient"] = {**NAMED["hidden-aversion-fickle"], "pickiness_range": (0.35, 0.65)}
# "-fickle-capped": drop logits' mean -0.7 (was -1.0) and every probability capped at 0.6 (was 0.8), so that the
# validation and test h1s drop alike on the side they dislike (most at the cap in both); it lowered 3 - 1.
NAMED["hidden-aversion-fickle-capped"] = {**NAMED["hidden-aversion-fickle"], "profile_clip": (0.01, 0.6),
                                          "profile_mean": (-0.7, -0.7, -2.0, 0.45, -3.4, 0.15)}
# The versioned distributions of the shipped suites. hhrc-v1: the dataclass's own fields (the default until
# 2026-12-24); hhrc-v2 (the default since): hidden-aversion-fickle with 2 to 4 sub-goals (the paper's tasks
# differ in how many), chosen on validation (docs/game.md): evidence about h2 keeps accumulating over episodes.
NAMED["hhrc-v1"] = {}
NAMED["hhrc-v2"] = {**NAMED["hidden-aversion-fickle"], "min_subgoals": 2}
DEFAULT_NAME = "hhrc-v2"


def canonical_split(split: str) -> str:
    if split not in SPLITS:
        raise ValueError(f"split: expected one of {SPLITS}, got {split!r}")
    return SPLIT_ALIASES.get(split, split)


@dataclass(frozen=True)
class TaskDistribution:
    min_subgoals: int = 2
    max_subgoals: int = MAX_SUBGOALS
    # Probability that a sub-goal's need also accepts a color of another sub-goal.
    share_prob: float = 0.25
    # Probability of one spare block of a color beyond what the structure needs.
    spare_prob: float = 0.3
    # horizon = horizon_factor * (blocks in the structure) + horizon_extra
    horizon_factor: float = 2.0
    horizon_extra: int = 4
    # h1: z ~ N(mean, diag(std) corr diag(std)) over H1_DIMS (logits for probabilities, rates as they are)
    profile_mean: tuple = (-1.6, -1.6, -2.8, 0.45, -3.4, 0.15)
    profile_std: tuple = (1.0, 1.0, 0.5, 0.3, 0.5, 0.15)
    profile_corr: tuple = (
        (1.0, -0.6, 0.2, 0.0, 0.2, 0.0),
        (-0.6, 1.0, 0.0, 0.1, 0.3, 0.1),
        (0.2, 0.0, 1.0, -0.3, 0.2, 0.0),
        (0.0, 0.1, -0.3, 1.0, 0.0, 0.2),
        (0.2, 0.3, 0.2, 0.0, 1.0, -0.3),
        (0.0, 0.1, 0.0, 0.2, -0.3, 1.0),
    )
    # Probabilities are clipped into this range after the logistic; rates into rate_clip.
    profile_clip: tuple[float, float] = (0.01, 0.8)
    rate_clip: tuple[float, float] = (-1.0, 2.0)
    # Regions (see the module docstring).
    bands: tuple[float, float] = (0.6, 1.2)
    # True: the bands bound |a|, so repeat-or-switch (a's sign) is hidden in every region
    aversion_magnitude: bool = False
    fatigue_train_max: float = 0.75
    # h2's traits
    loyalty_range: tuple[float, float] = (0.5, 0.75)
    dislike_prob: float = 0.9
    pickiness_range: tuple[float, float] = (0.6, 0.95)
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not 1 <= self.min_subgoals <= self.max_subgoals <= len(SUBGOAL_NAMES):
            raise ValueError(f"min_subgoals/max_subgoals: need 1 <= min <= max <= {len(SUBGOAL_NAMES)}")
        if 2 * self.max_subgoals > len(COLOR_NAMES):
            raise ValueError("max_subgoals: each sub-goal takes two colors of the palette")
        cov = self.profile_cov
        if cov.shape != (6, 6) or not np.allclose(cov, cov.T) or np.any(np.linalg.eigvalsh(cov) <= 0):
            raise ValueError("profile_corr/profile_std: the covariance must be a symmetric positive definite 6x6 matrix")
        lo, hi = self.bands
        if not lo < hi:
            raise ValueError("bands: need low < high")
        # Not a field (equality, repr and replace() ignore it): the sampler's factors, computed once.
        object.__setattr__(self, "_mvn", _mvn_factors(self.profile_mean, self.profile_std, self.profile_corr))
        # clipped draws are valid H1Profile values by construction when the clips lie inside its bounds
        (p_lo, p_hi), (r_lo, r_hi) = self.profile_clip, self.rate_clip
        valid = 0.0 <= p_lo and p_hi < 1.0 and -RATE_BOUND <= r_lo and r_hi <= RATE_BOUND and p_lo <= p_hi
        object.__setattr__(self, "_valid_clips", bool(valid and r_lo <= r_hi))

    @property
    def profile_cov(self) -> np.ndarray:
        d = np.diag(np.asarray(self.profile_std, dtype=float))
        return d @ np.asarray(self.profile_corr, dtype=float) @ d

    @classmethod
    def default(cls) -> "TaskDistribution":
        """The distribution the main job trains and tests on: hhrc-v2's (`TaskDistribution()` is hhrc-v1's)."""
        return cls.named(DEFAULT_NAME)

    @classmethod
    def named(cls, name: str) -> "TaskDistribution":
        """A named distribution: hhrc-v1's fields (the dataclass's) with those of `NAMED[name]` replaced
        (the suites' "hhrc-v1" and "hhrc-v2", and the candidates of docs/game.md)."""
        if name not in NAMED:
            raise ValueError(f"named distribution: expected one of {sorted(NAMED)}, got {name!r}")
        return replace(cls(), **NAMED[name])

    @classmethod
    def suite(cls, name: str, split: str | None = None):
        """A named, versioned task list shipped with the package (see `suites.py`)."""
        from hhrc_suite.tasks.suites import load_suite

        suite = load_suite(name)
        return suite if split is None else suite[canonical_split(split)]

    # ---- h1 -----------------------------------------------------------------------------
    def region(self, profile: H1Profile) -> str:
        """"train", "validation", "test" or "test-extrapolation" for an h1 profile."""
        return self._region_of(self.switch_aversion(profile), profile.fatigue)

    @staticmethod
    def switch_aversion(profile: H1Profile) -> float:
        """h1's switch aversion a = logit(drop_switch) - logit(drop_repeat), the axis the regions' bands cut."""
        return _logit(profile.drop_switch) - _logit(profile.drop_repeat)

    def _region_of(self, aversion: float, fatigue: float) -> str:
        if fatigue > self.fatigue_train_max:
            return "test-extrapolation"
        if self.aversion_magnitude:
            aversion = abs(aversion)
        lo, hi = self.bands
        return "train" if aversion <= lo else ("validation" if aversion <= hi else "test")

    def is_heldout_profile(self, profile: H1Profile) -> bool:
        return self.region(profile).startswith("test")

    def profile_from_vector(self, z) -> H1Profile:
        """The H1Profile of a point z in the MVN's space (clipped as in sampling)."""
        z = np.asarray(z, dtype=float)
        lo, hi = self.profile_clip
        rlo, rhi = self.rate_clip
        p = np.clip(_sigmoid(z[list(_PROB_DIMS)]), lo, hi)
        r = np.clip(z[[3, 5]], rlo, rhi)
        return H1Profile(float(p[0]), float(p[1]), hesitate=float(p[2]), mispass=float(p[3]),
                         fatigue=float(r[0]), confusion=float(r[1]))

    def sample_profile(self, rng: np.random.Generator, split: str = "train") -> H1Profile:
        return self._draw_profile(rng, canonical_split(split))[0]

    def _draw_profile(self, rng: np.random.Generator, split: str) -> tuple[H1Profile, str]:
        """(profile, region): `profile_from_vector` of MVN draws until one falls in `split`.

        The same floats as `profile_from_vector` and `region` (numpy's ufuncs give the same float for an
        element on any array length; + and / are IEEE in Python too; np.clip is max then min), without
        building a profile for a rejected draw.
        """
        chol, mean = self._mvn
        lo, hi = (float(x) for x in self.profile_clip)
        rlo, rhi = (float(x) for x in self.rate_clip)
        for _ in range(10_000):
            z = mean + chol @ rng.standard_normal(6)
            e = np.exp(-z).tolist()  # _sigmoid's exp, of every dimension (the rates' are not used)
            zl = z.tolist()
            fatigue, confusion = min(max(zl[3], rlo), rhi), min(max(zl[5], rlo), rhi)
            drop_repeat, drop_switch, hesitate, mispass = (min(max(1.0 / (1.0 + e[i]), lo), hi) for i in _PROB_DIMS)
            if fatigue > self.fatigue_train_max:
                region = "test-extrapolation"
            else:
                d = np.array((drop_repeat, drop_switch))
                lg = (np.log(d) - np.log1p(-d)).tolist()  # _logit of both
                region = self._region_of(lg[1] - lg[0], fatigue)
            if region.split("-")[0] == split:
                fields = dict(drop_repeat=drop_repeat, drop_switch=drop_switch, hesitate=hesitate, mispass=mispass,
                              fatigue=fatigue, confusion=confusion)
                return (prevalidated(H1Profile, **fields) if self._valid_clips else H1Profile(**fields)), region
        raise RuntimeError(f"sample_profile: the {split} region holds (almost) no mass; move its bounds")

    # ---- h2 -----------------------------------------------------------------------------
    def sample_h2(self, rng: np.random.Generator, subgoals, order) -> H2Traits:
        order = tuple(order)
        # itertools.permutations(order) without its first (order itself), as index tuples made once
        others = _permutations(len(order))[1:]
        alt = tuple(order[i] for i in others[int(rng.integers(len(others)))]) if others else order
        loyalty = float(rng.uniform(*self.loyalty_range))
        choice = sorted({c for sg in subgoals for nd in sg.needs if len(nd.colors) > 1 for c in nd.colors},
                        key=COLOR_NAMES.index)
        disliked, pickiness = (), 0.0
        if choice and rng.random() < self.dislike_prob:
            disliked = (choice[int(rng.integers(len(choice)))],)
            pickiness = float(rng.uniform(*self.pickiness_range))
        return H2Traits(alt, loyalty, disliked, pickiness)

    # ---- structure ------------------------------------------------------------------------
    def sample_structure(self, rng: np.random.Generator) -> TaskSpec:
        """A random task without an h1 profile."""
        return TaskSpec(**self._structure_fields(rng))

    def _structure_fields(self, rng: np.random.Generator) -> dict:
        for _ in range(1000):  # rejection: a shared color may ask for more than a color can hold
            fields = self._draw_structure(rng)
            if fields is not None:
                return fields
        raise RuntimeError("sample_structure: no valid structure in 1000 draws; check the bounds")

    def _draw_subgoals(self, rng: np.random.Generator, n_sub: int) -> list[tuple]:
        """`_subgoal` entries of a random structure of `n_sub` sub-goals (the draws in a fixed order)."""
        integers, random = rng.integers, rng.random
        palette = [COLOR_NAMES[i] for i in rng.permutation(len(COLOR_NAMES)).tolist()]
        subgoals = []
        for s in range(n_sub):
            a, b = palette[2 * s], palette[2 * s + 1]
            kind = int(integers(3))
            if kind == 0:  # one need, either of two colors: the interleaving is the robot's choice
                needs = [((a, b), int(integers(2, 4)))]
            elif kind == 1:  # two needs of one color each
                needs = [((a,), int(integers(1, 3))), ((b,), int(integers(1, 3)))]
            else:  # one color only
                needs = [((a,), int(integers(1, 4)))]
            if n_sub > 1 and random() < self.share_prob:
                other = int(integers(n_sub - 1))  # uniform over the other sub-goals, as rng.choice would draw
                shared = palette[2 * (other + (other >= s))]
                colors = needs[0][0]
                if shared not in colors:
                    needs[0] = (colors + (shared,), needs[0][1])
            subgoals.append(_subgoal(SUBGOAL_NAMES[s], tuple(needs)))
        return subgoals

    def _draw_structure(self, rng: np.random.Generator) -> dict | None:
        n_sub = int(rng.integers(self.min_subgoals, self.max_subgoals + 1))
        subgoals = self._draw_subgoals(rng, n_sub)
        # Generous supply: every color covers all the needs that accept it (see game.is_generous).
        blocks: dict[str, int] = {}
        for sg, _, _ in subgoals:
            for nd in sg.needs:
                for c in nd.colors:
                    blocks[c] = blocks.get(c, 0) + nd.count
        if max(blocks.values()) > MAX_BLOCKS_PER_COLOR:
            return None
        for c in list(blocks):
            if rng.random() < self.spare_prob and blocks[c] < MAX_BLOCKS_PER_COLOR:
                blocks[c] += 1
        order = tuple(SUBGOAL_NAMES[i] for i in rng.permutation(n_sub).tolist())
        horizon = int(self.horizon_factor * sum(size for _, _, size in subgoals) + self.horizon_extra)
        blocks = {c: blocks[c] for c in COLOR_NAMES if c in blocks}  # palette order, stable JSON
        # the name: sha1 of repr((blocks, [subgoals], order, horizon)), from the memoised reprs
        text = f"({blocks!r}, [{', '.join(r for _, r, _ in subgoals)}], {order!r}, {horizon!r})"
        digest = hashlib.sha1(text.encode()).hexdigest()[:8]
        return dict(name=f"task-{digest}", blocks=blocks, subgoals=tuple(sg for sg, _, _ in subgoals), order=order,
                    horizon=horizon)

    def sample(self, rng: np.random.Generator, split: str = "train") -> TaskSpec:
        """A random task of `split` with its h1 profile and h2 traits set. Same generator state, same task."""
        split = canonical_split(split)
        fields = self._structure_fields(rng)
        profile, region = self._draw_profile(rng, split)
        h2 = self.sample_h2(rng, fields["subgoals"], fields["order"])
        meta = {"split": split, "region": region}
        if fields["horizon"] < sum(sg.size for sg in fields["subgoals"]):
            return TaskSpec(**fields, h1=profile, h2=h2, meta=meta)  # validation raises, naming the horizon
        return prevalidated(TaskSpec, **fields, h1=profile, meta=meta, h2=h2)

    def sample_many(self, rng: np.random.Generator, n: int, split: str = "train") -> list[TaskSpec]:
        return [self.sample(rng, split) for _ in range(n)]
