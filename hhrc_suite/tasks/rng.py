"""One seeded generator per concern, all derived from one integer seed.

`task` draws tasks and missing h1 profiles, `humans` draws the humans'
decisions, `layout` is for a physics body's own randomness (block placement,
motion noise). Drawing from one never shifts the others.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class GameRngs:
    task: np.random.Generator
    humans: np.random.Generator
    layout: np.random.Generator


def make_rngs(seed: int | None) -> GameRngs:
    task, humans, layout = np.random.SeedSequence(seed).spawn(3)
    return GameRngs(np.random.default_rng(task), np.random.default_rng(humans), np.random.default_rng(layout))
