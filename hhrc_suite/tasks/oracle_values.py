"""Exact-oracle values of tasks, cached: the 1.0 of every normalised score costs seconds per task.

`exact_oracle_values(specs)` returns `planner.expected_optimal_return` of each task. Values of the
shipped suites' tasks come from `tasks/references/oracle_values.json`; a task not in it is computed.
The cache holds a fingerprint of the source of the modules that define the value (planner, game,
humans, reward, spec): edit any of them and the cache is ignored (values recomputed, never stale).
Rewrite it after such an edit with

    python -m hhrc_suite.tasks.oracle_values [SUITE ...]

or, to re-fingerprint an edit that should not change any value, recompute exactly the tasks the cache
holds now and print the largest change (it must be 0):

    python -m hhrc_suite.tasks.oracle_values --keep-tasks
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path
from typing import Iterable

from hhrc_suite.tasks.spec import TaskSpec

CACHE_PATH = Path(__file__).resolve().parent / "references" / "oracle_values.json"
_SOURCES = ("planner.py", "game.py", "humans.py", "reward.py", "spec.py")


def rules_fingerprint() -> str:
    """sha256 over the source of the modules that define the exact oracle's value."""
    h = hashlib.sha256()
    here = Path(__file__).resolve().parent
    for name in _SOURCES:
        h.update(name.encode())
        h.update((here / name).read_bytes())
    return h.hexdigest()[:16]


def task_key(spec: TaskSpec) -> str:
    """Content hash of a task (its name left out: the value does not depend on it)."""
    d = spec.to_dict()
    d.pop("name", None)
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:20]


def load_cache(path: Path = CACHE_PATH) -> dict[str, float]:
    """{task_key: value} of a cache written for the current rules; {} if absent or stale."""
    if not path.exists():
        return {}
    data = json.loads(path.read_text())
    if data.get("rules_fingerprint") != rules_fingerprint():
        return {}
    return {k: float(v) for k, v in data.get("values", {}).items()}


def exact_oracle_values(specs: Iterable[TaskSpec], cache: dict[str, float] | None = None) -> list[float]:
    """The exact oracle's expected return of each task (cached values where the cache holds them)."""
    from hhrc_suite.tasks.planner import expected_optimal_return

    cache = load_cache() if cache is None else cache
    out = []
    for spec in specs:
        key = task_key(spec)
        if key not in cache:
            cache[key] = float(expected_optimal_return(spec))
        out.append(cache[key])
    return out


def write_cache(specs: Iterable[TaskSpec], path: Path = CACHE_PATH) -> int:
    """Compute (or keep) the values of ``specs`` and write the cache; returns how many it holds."""
    cache = load_cache(path)
    exact_oracle_values(specs, cache)
    text = json.dumps({"rules_fingerprint": rules_fingerprint(), "values": dict(sorted(cache.items()))}, indent=0)
    tmp = path.with_name(path.name + ".tmp")  # a run reading the cache meanwhile sees the old file or the new
    tmp.write_text(text + "\n")
    os.replace(tmp, path)
    return len(cache)


def main(argv=None) -> None:
    from hhrc_suite.tasks.suites import available_suites, load_suite

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("suites", nargs="*", help="suites whose tasks to cache (default: every shipped suite)")
    parser.add_argument("--splits", nargs="+", default=["train", "validation", "test"])
    parser.add_argument("--keep-tasks", action="store_true",
                        help="recompute only the tasks the cache file holds now (any fingerprint); "
                             "print the largest change")
    args = parser.parse_args(argv)
    specs = [spec for name in (args.suites or available_suites()) for split in args.splits
             for spec in load_suite(name)[split]]
    if not args.keep_tasks:
        print(f"{write_cache(specs)} values in {CACHE_PATH}")
        return
    before = {k: float(v) for k, v in json.loads(CACHE_PATH.read_text()).get("values", {}).items()}
    specs = list({task_key(s): s for s in specs if task_key(s) in before}.values())
    if len(specs) < len(before):
        raise SystemExit(f"--keep-tasks: {len(before) - len(specs)} cached tasks are in none of the suites' "
                         "splits given")
    write_cache(specs)
    after = {k: float(v) for k, v in json.loads(CACHE_PATH.read_text())["values"].items()}
    change = max(abs(after[k] - v) for k, v in before.items())
    print(f"{len(after)} values in {CACHE_PATH}; largest change {change:.3g}")


if __name__ == "__main__":
    main()
