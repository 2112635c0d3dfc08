"""Random tasks, h1 profiles, and the held-out region.

Every difference the paper lists varies from task to task: which colors and how
many blocks, how many sub-goals, h2's order of them, and what each requires.
h1's profile is drawn in logit space from a bivariate normal with a full
covariance (negatively correlated: see `humans.py`).

Held-out region (the paper's validation): a task is held out when its h1's
"switch aversion" d = logit(drop_switch) - logit(drop_repeat) lies in
`heldout_band` (default [0.6, 1.4]). `sample(rng, split="train")` never returns
such a task, `split="heldout"` always does, by rejection on the profile. The
structure of held-out tasks is drawn exactly as in training: what is new is the
human.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import numpy as np

from hhrc_suite.tasks.spec import (
    COLOR_NAMES,
    MAX_BLOCKS_PER_COLOR,
    MAX_SUBGOALS,
    H1Profile,
    Need,
    Subgoal,
    TaskSpec,
)

SPLITS = ("train", "heldout")
SUBGOAL_NAMES = ("base", "wall", "arch", "roof")


def _logit(p: float) -> float:
    return float(np.log(p) - np.log1p(-p))


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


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
    # h1's profile: logits of (drop_repeat, drop_switch) ~ N(mean, cov)
    profile_mean: tuple[float, float] = (-1.2, -1.2)
    profile_cov: tuple[tuple[float, float], tuple[float, float]] = ((1.5, -1.2), (-1.2, 1.5))
    # Probabilities are clipped into this range after the logistic.
    profile_clip: tuple[float, float] = (0.01, 0.8)
    heldout_band: tuple[float, float] = (0.6, 1.4)
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        if not 1 <= self.min_subgoals <= self.max_subgoals <= MAX_SUBGOALS:
            raise ValueError(f"min_subgoals/max_subgoals: need 1 <= min <= max <= {MAX_SUBGOALS}")
        if 2 * self.max_subgoals > len(COLOR_NAMES):
            raise ValueError("max_subgoals: each sub-goal takes two colors of the palette")
        cov = np.asarray(self.profile_cov, dtype=float)
        if cov.shape != (2, 2) or not np.allclose(cov, cov.T) or np.any(np.linalg.eigvalsh(cov) <= 0):
            raise ValueError("profile_cov: must be a symmetric positive definite 2x2 matrix")
        lo, hi = self.heldout_band
        if not lo < hi:
            raise ValueError("heldout_band: need low < high")

    @classmethod
    def default(cls) -> "TaskDistribution":
        """The distribution the main job trains and tests on."""
        return cls()

    # ---- h1 -----------------------------------------------------------------------------
    def is_heldout_profile(self, profile: H1Profile) -> bool:
        d = _logit(profile.drop_switch) - _logit(profile.drop_repeat)
        lo, hi = self.heldout_band
        return lo <= d <= hi

    def sample_profile(self, rng: np.random.Generator, split: str = "train") -> H1Profile:
        if split not in SPLITS:
            raise ValueError(f"split: expected one of {SPLITS}, got {split!r}")
        lo, hi = self.profile_clip
        chol = np.linalg.cholesky(np.asarray(self.profile_cov, dtype=float))
        for _ in range(10_000):
            z = np.asarray(self.profile_mean) + chol @ rng.standard_normal(2)
            p = np.clip(_sigmoid(z), lo, hi)
            profile = H1Profile(float(p[0]), float(p[1]))
            if self.is_heldout_profile(profile) == (split == "heldout"):
                return profile
        raise RuntimeError("sample_profile: the held-out band holds (almost) no mass; widen it")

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

    def _draw_structure(self, rng: np.random.Generator) -> dict | None:
        n_sub = int(rng.integers(self.min_subgoals, self.max_subgoals + 1))
        palette = [COLOR_NAMES[i] for i in rng.permutation(len(COLOR_NAMES))]
        own = [palette[2 * s : 2 * s + 2] for s in range(n_sub)]
        subgoals = []
        for s in range(n_sub):
            a, b = own[s]
            kind = int(rng.integers(3))
            if kind == 0:  # one need, either of two colors: the interleaving is the robot's choice
                needs = [Need((a, b), int(rng.integers(2, 4)))]
            elif kind == 1:  # two needs of one color each
                needs = [Need((a,), int(rng.integers(1, 3))), Need((b,), int(rng.integers(1, 3)))]
            else:  # one color only
                needs = [Need((a,), int(rng.integers(1, 4)))]
            if n_sub > 1 and rng.random() < self.share_prob:
                other = int(rng.choice([o for o in range(n_sub) if o != s]))
                first = needs[0]
                shared = own[other][0]
                if shared not in first.colors:
                    needs[0] = Need(first.colors + (shared,), first.count)
            subgoals.append(Subgoal(SUBGOAL_NAMES[s], tuple(needs)))
        # Generous supply: every color covers all the needs that accept it (see game.is_generous).
        blocks: dict[str, int] = {}
        for sg in subgoals:
            for nd in sg.needs:
                for c in nd.colors:
                    blocks[c] = blocks.get(c, 0) + nd.count
        if max(blocks.values()) > MAX_BLOCKS_PER_COLOR:
            return None
        for c in list(blocks):
            if rng.random() < self.spare_prob and blocks[c] < MAX_BLOCKS_PER_COLOR:
                blocks[c] += 1
        order = tuple(SUBGOAL_NAMES[i] for i in rng.permutation(n_sub))
        size = sum(sg.size for sg in subgoals)
        horizon = int(self.horizon_factor * size + self.horizon_extra)
        blocks = {c: blocks[c] for c in COLOR_NAMES if c in blocks}  # palette order, stable JSON
        digest = hashlib.sha1(repr((blocks, subgoals, order, horizon)).encode()).hexdigest()[:8]
        return dict(name=f"task-{digest}", blocks=blocks, subgoals=tuple(subgoals), order=order, horizon=horizon)

    def sample(self, rng: np.random.Generator, split: str = "train") -> TaskSpec:
        """A random task of `split` with its h1 profile set. Same generator state, same task."""
        fields = self._structure_fields(rng)
        profile = self.sample_profile(rng, split)
        return TaskSpec(**fields, h1=profile, meta={"split": split})

    def sample_many(self, rng: np.random.Generator, n: int, split: str = "train") -> list[TaskSpec]:
        return [self.sample(rng, split) for _ in range(n)]
