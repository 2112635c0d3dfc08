"""Named benchmark suites: fixed train / validation / test task lists shipped as versioned JSON.

A suite (`tasks/suites/<name>.json`) freezes the tasks, h1 profiles and h2 traits that
`TaskDistribution` drew when it was written, so results stay comparable when the sampler's code
changes (as Meta-World ships ML10 and ML45). Load one with `load_suite("hhrc-v1")` or
`TaskDistribution.suite("hhrc-v1", "test")`; write a new version with

    python -m hhrc_suite.tasks.suites hhrc-v2 --seed 0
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


def available_suites() -> list[str]:
    return sorted(p.stem for p in SUITE_DIR.glob("*.json"))


@functools.lru_cache(maxsize=None)
def suite_sizes(name: str) -> dict[str, int]:
    """Tasks per split of a shipped suite."""
    return {split: len(tasks) for split, tasks in load_suite(name).items()}


def load_suite(name: str) -> dict[str, list[TaskSpec]]:
    """{"train": [...], "validation": [...], "test": [...]} of a shipped suite (TaskSpecError if bad)."""
    path = SUITE_DIR / f"{name}.json"
    if not path.exists():
        raise KeyError(f"suite {name!r}: not shipped (available: {available_suites()})")
    data = json.loads(path.read_text())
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


def write_suite(name: str, seed: int = 0, sizes: dict | None = None) -> Path:
    from hhrc_suite.tasks.distribution import TaskDistribution

    dist, sizes = TaskDistribution.default(), sizes or SIZES
    rng = np.random.default_rng(seed)
    data = {"name": name, "version": 1, "generator": {"distribution": "TaskDistribution.default()", "seed": seed}}
    for split in SUITE_SPLITS:
        data[split] = [{**t.to_dict(), "meta": {"region": t.meta["region"]}} for t in dist.sample_many(rng, sizes[split], split)]
    path = SUITE_DIR / f"{name}.json"
    path.write_text(json.dumps(data, separators=(",", ":")) + "\n")
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print(write_suite(args.name, args.seed))


if __name__ == "__main__":
    main()
