"""Named benchmark suites: fixed train / validation / test task lists shipped as versioned JSON.

A suite (`tasks/suites/<name>.json`) freezes the tasks, h1 profiles and h2 traits that
`TaskDistribution` drew when it was written, so results stay comparable when the sampler's code
changes (as Meta-World ships ML10 and ML45). Load one with `load_suite("hhrc-v1")` or
`TaskDistribution.suite("hhrc-v1", "test")`; write a new version with

    python -m hhrc_suite.tasks.suites hhrc-v3 --seed 0 [--distribution NAME]

Shipped: hhrc-v1 (drawn from `TaskDistribution.named("hhrc-v1")`, the default until 2026-12-24) and
hhrc-v2 (from `TaskDistribution.named("hhrc-v2")`, the default since: h2 follows its main order with
probability 0.45-0.6, h1's drop logits spread wider, no shared colors, a tight horizon; docs/game.md). A suite's file names the distribution
it was drawn from (`suite_distribution`), the prior of the references scored on it.
"""

from __future__ import annotations

import argparse
import functools
import json
from pathlib import Path

import numpy as np

from hhrc_suite.tasks.spec import TaskSpec, TaskSpecError

SUITE_DIR = Path(__file__).resolve().parent / "suites"
SUITE_SPLITS = ("train", "validation", "test")
SIZES = {"train": 150, "validation": 40, "test": 200}
LEGACY_GENERATORS = {"TaskDistribution.default()": "hhrc-v1"}


def available_suites() -> list[str]:
    return sorted(p.stem for p in SUITE_DIR.glob("*.json"))


@functools.lru_cache(maxsize=None)
def suite_sizes(name: str) -> dict[str, int]:
    """Tasks per split of a shipped suite."""
    return {split: len(tasks) for split, tasks in load_suite(name).items()}


def _suite_file(name: str) -> dict:
    """The parsed JSON of a shipped suite (KeyError naming the shipped ones if there is none)."""
    path = SUITE_DIR / f"{name}.json"
    if not path.exists():
        raise KeyError(f"suite {name!r}: not shipped (available: {available_suites()})")
    return json.loads(path.read_text())


def load_suite(name: str) -> dict[str, list[TaskSpec]]:
    """{"train": [...], "validation": [...], "test": [...]} of a shipped suite (TaskSpecError if bad)."""
    data = _suite_file(name)
    out = {}
    for split in SUITE_SPLITS:
        if split not in data:
            raise TaskSpecError(f"suite {name!r}: missing split {split!r}")
        out[split] = []
        for i, raw in enumerate(data[split]):
            meta = raw.pop("meta", {})
            spec = TaskSpec.from_dict(raw)
            spec.meta.update(meta, split=split)
            out[split].append(spec)
    return out


def suite_distribution_name(name: str) -> str:
    """The named distribution (`TaskDistribution.named`) a shipped suite was drawn from: the prior that
    references such as the Bayes-adaptive policy must assume on its tasks."""
    generator = _suite_file(name).get("generator", {}).get("distribution")
    # hhrc-v1 was written while TaskDistribution.default() was hhrc-v1's distribution
    return LEGACY_GENERATORS.get(generator, generator)


def suite_distribution(name: str):
    from hhrc_suite.tasks.distribution import TaskDistribution

    return TaskDistribution.named(suite_distribution_name(name))


def write_suite(name: str, seed: int = 0, sizes: dict | None = None, distribution: str | None = None) -> Path:
    from hhrc_suite.tasks.distribution import DEFAULT_NAME, TaskDistribution

    distribution = distribution or DEFAULT_NAME
    dist, sizes = TaskDistribution.named(distribution), sizes or SIZES
    rng = np.random.default_rng(seed)
    data = {"name": name, "version": 1, "generator": {"distribution": distribution, "seed": seed}}
    for split in SUITE_SPLITS:
        data[split] = [{**t.to_dict(), "meta": {"region": t.meta["region"]}} for t in dist.sample_many(rng, sizes[split], split)]
    path = SUITE_DIR / f"{name}.json"
    path.write_text(json.dumps(data, separators=(",", ":")) + "\n")
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--distribution", default=None, help="TaskDistribution.named(NAME) (default: the default's)")
    args = parser.parse_args(argv)
    print(write_suite(args.name, args.seed, distribution=args.distribution))


if __name__ == "__main__":
    main()
