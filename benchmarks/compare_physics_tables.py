"""Compare two tables of ``bench_physics_real.py`` results episode by episode, and count walls over a bound.

    python compare_physics_tables.py results/physics_real_v30_sleep_seed{}.json \
        results/physics_real_v29_sleep_seed{}.json --seeds 0-11

``{}`` in each pattern is the task seed. Every episode (policy, task) of NEW is matched with OLD's; the script
prints how many have the same physics, symbolic and metrics entries exactly, each one that differs (with the
metric keys that do), the episodes over ``--wall-bound`` seconds of wall time, and the CPU-time ratio NEW/OLD
(the box's speed drifts, so walls of two tables run at different times compare only roughly; CPU on a quiet box
is the better ratio), and, where both tables recorded it, the ratio of the box's speed reference (CPU per step of
robosuite's Lift before each episode).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path


def seed_range(text: str) -> list[int]:
    """``"0-11"`` or ``"3,8"`` -> the list of seeds."""
    seeds = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi or lo) + 1))
    return seeds


def load_episodes(pattern: str, seed: int) -> dict:
    path = Path(pattern.format(seed))
    if not path.exists():
        raise SystemExit(f"no result file {path} (pattern {pattern!r}, seed {seed})")
    return {(e["policy"], e["task"]): e for e in json.loads(path.read_text())["episodes"]}


def _equal(a, b, atol: float) -> bool:
    """Entries equal, floats (also inside lists and dicts) within ``atol``."""
    if isinstance(a, float) and isinstance(b, float):
        return abs(a - b) <= atol
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y, atol) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k], atol) for k in a)
    return a == b


def compare(new_pattern: str, old_pattern: str, seeds: list[int], wall_bound: float, atol: float = 0.0) -> dict:
    """Metric keys only one table has (added to the bench later) are left out of the comparison."""
    same, differ, over, cpu_ratio, walls, over_cpu, ref_ratio = 0, [], [], [], [], 0, []
    for s in seeds:
        new, old = load_episodes(new_pattern, s), load_episodes(old_pattern, s)
        missing = sorted(set(old) - set(new))
        if missing:
            raise SystemExit(f"seed {s}: episodes {missing[:5]} of OLD are missing from NEW")
        for key, e in sorted(new.items()):
            o = old[key]
            keys = [k for k in e["metrics"].keys() & o["metrics"].keys()
                    if not _equal(e["metrics"][k], o["metrics"][k], atol)]
            if not keys and _equal(e["physics"], o["physics"], atol) and _equal(e["symbolic"], o["symbolic"], atol):
                same += 1
            else:
                keys = sorted(keys)
                differ.append((s, *key, keys, e["physics"]["return"] != o["physics"]["return"]))
            walls.append(e["wall_s"])
            if e["wall_s"] > wall_bound:
                over.append((round(e["wall_s"], 1), s, *key))
            over_cpu += e["cpu_s"] > wall_bound
            cpu_ratio.append(e["cpu_s"] / o["cpu_s"])
            if e.get("reference_step_s") and o.get("reference_step_s"):  # (tables from 2026-12-25 on record it)
                ref_ratio.append(e["reference_step_s"] / o["reference_step_s"])
    return {"episodes": same + len(differ), "same": same, "differ": differ, "over": sorted(over, reverse=True),
            "over_cpu": over_cpu, "max_wall_s": max(walls), "median_wall_s": statistics.median(walls),
            "median_cpu_ratio": statistics.median(cpu_ratio),
            "median_reference_ratio": statistics.median(ref_ratio) if ref_ratio else None}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("new", help="result file pattern, {} for the task seed")
    ap.add_argument("old", help="the table to compare with, same form")
    ap.add_argument("--seeds", default="0-11")
    ap.add_argument("--wall-bound", type=float, default=20.0, help="seconds (issue 10's bound)")
    ap.add_argument("--atol", type=float, default=0.0, help="floats within this count as the same (default: exact)")
    a = ap.parse_args()
    r = compare(a.new, a.old, seed_range(a.seeds), a.wall_bound, a.atol)
    returns = sum(d[4] for d in r["differ"])
    within = f" (floats within {a.atol:g})" if a.atol else ""
    print(f"{r['episodes']} episodes: {r['same']} the same in every entry{within}, {len(r['differ'])} differ "
          f"({returns} in their physics return)")
    for s, policy, task, keys, ret in r["differ"]:
        print(f"  {s}:{policy}:{task} metrics {keys}{' and its return' if ret else ''}")
    print(f"wall: {len(r['over'])} of {r['episodes']} over {a.wall_bound:g} s; max {r['max_wall_s']:.1f} s, "
          f"median {r['median_wall_s']:.1f} s; {r['over_cpu']} over it in CPU time; CPU new/old median "
          f"{r['median_cpu_ratio']:.2f}" + (f"; the box's speed reference new/old median {r['median_reference_ratio']:.2f}"
                                            if r["median_reference_ratio"] else ""))
    for w in r["over"][:20]:
        print("  ", w)


if __name__ == "__main__":
    main()
