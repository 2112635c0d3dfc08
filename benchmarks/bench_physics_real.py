"""Is the physics body real? Oracle and random episodes of hhrc/Build-v0 against the symbolic body.

    cd benchmarks && nice -n 19 ../.venv/bin/python bench_physics_real.py --tasks 20 --out results/physics_real_v3.json

Per episode (task k of the default distribution's ``--split`` sampled with ``--task-seed``, seed k):
physics and symbolic returns with the same policy and seed, whether physics truncated (and its
charge), physical failures per step, human-robot contacts (safety events, force), the deepest
contact penetration over all control steps, the sub-goal state read from the physics against the
core's, finished parts still standing after 1 s of sim time (arm held still), every change of holder (robot -> h1, h1 -> h2) with
the receiving hand's distance to the block and its contact force at the switch, control steps a
block spent welded to a hand without touching it, and under a palm facing down, the deepest
penetration per pair of body kinds (block|table, block|h1, h1|robot, ...), wall and CPU time, the
machine's load average (wall time means little on a loaded box; CPU time less so) and, measured just before each
episode, the CPU time a step of robosuite's own Lift takes (``reference_step_s``, common.speed_reference: the box's
speed then, so that tables run on different days compare as ratios). The policies: the exact oracle
and a random policy (uniform over the action mask, seeded by the episode's seed), on the same tasks.
Results are rewritten after every episode (a cut-short run keeps what it measured); the must-show
figures per policy are printed at the end.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import gymnasium as gym
import numpy as np
from common import report, speed_reference  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.flags import physics_flags
from hhrc_suite.models import box_collision
from hhrc_suite.tasks.distribution import TaskDistribution
from hhrc_suite.tasks.policies import OraclePolicy, RandomPolicy

POLICIES = {"oracle": OraclePolicy, "random": RandomPolicy}


def play(env, policy, seed):
    o, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    policy.reset()
    steps, failures, trunc_phys, charge = 0, 0, False, 0.0
    term = trunc = False
    while not (term or trunc):
        a = policy.act(o, info["action_mask"], rng, game=env.unwrapped.game)
        o, r, term, trunc, info = env.step(a)
        steps += 1
        if info.get("physical_failure") is not None:
            failures += 1
        charge += info.get("truncation_charge", 0.0)
        trunc_phys = trunc_phys or (trunc and info.get("truncation_charge", 0.0) != 0.0)
    return {"return": float(info["episode_return"]), "steps": steps, "failure_steps": failures,
            "truncated_by_physics": bool(trunc_phys), "truncation_charge": float(charge),
            "terminated": bool(term)}


def stand_for(e, seconds: float = 1.0) -> list[bool]:
    """Hold the arm still (gripper open) for ``seconds`` of sim time; then, per finished sub-goal,
    whether all its blocks still rest stacked where they belong."""
    hold = np.zeros(e.action_dim)
    hold[-1] = -1.0
    for _ in range(int(round(seconds * e.control_freq))):
        e.step(hold)
    return e.parts_standing()


def watch_refusals(env) -> list:
    """The refusals' hand-back records (``script.refusal`` of human_refusal.py: h2's palm gap and contact force
    each control step of its push), collected by the env's control-step hook while an episode plays."""
    seen: dict = {}

    def hook(e):
        s = e.script
        if s is not None and getattr(s, "refusal", None) is not None:
            seen[id(s)] = (s, s.refusal)  # (holding s: no id is reused)

    env.unwrapped.on_control_step = hook
    return seen


def refusal_metrics(seen: dict) -> dict:
    recs = [r for _, r in seen.values()]
    forces = [f for r in recs for f in r["push_force_n"]]
    return {"refusals_handed_back": len(recs),
            "refusals_pushed_in_contact": sum(1 for r in recs if r["touched"] and r["push_gap_m"]
                                              and max(r["push_gap_m"]) < 0.0),
            "push_steps": len(forces), "push_force_n": [min(forces, default=0.0), float(np.mean(forces)) if forces else 0.0,
                                                        max(forces, default=0.0)]}


def physics_metrics(env) -> dict:
    e = env.unwrapped.sim_env
    g = e.game
    core = [sg.size - sum(r) for sg, r in zip(g.spec.subgoals, g.remaining)]
    built = e.subgoals_built()
    transfers = list(getattr(e, "transfers", []))
    weld = getattr(e, "weld_log", {"steps": 0, "no_contact": 0, "palm_down": 0})
    weld.setdefault("palm_down_unpinched", weld["palm_down"])  # a log without the key: no fingers around any
    return {
        "safety_events": len(e.safety_events),
        "safety_max_force_n": float(max((ev["force_n"] for ev in e.safety_events), default=0.0)),
        "safety_pairs": sorted({f"{ev['human_geom']}|{ev['robot_geom']}" for ev in e.safety_events}),
        "max_penetration_m": float(max(e.penetrations, default=0.0)),
        "deepest_contact": list(e.deepest_contact),
        "deepest_by_kind_m": dict(getattr(e, "deepest_by_kind", {})),
        "transfers": len(transfers),
        "transfers_with_gap": sum(1 for t in transfers if t["gap_m"] > 0.0),
        "max_transfer_gap_m": float(max((t["gap_m"] for t in transfers), default=0.0)),
        "weld_steps": int(weld["steps"]), "weld_steps_no_contact": int(weld["no_contact"]),
        "weld_steps_palm_down": int(weld["palm_down"]), "weld_steps_palm_down_unpinched": int(weld["palm_down_unpinched"]),
        "physical_failures": list(e.physical_failures),
        "subgoals_built": built, "subgoals_core": core, "built_agrees": built == core,
        "finished_parts": int(sum(g.done)), "parts_standing_after_1s": int(sum(stand_for(e))),
    }


def summarize(rows) -> dict:
    out = {}
    for pol in sorted({r["policy"] for r in rows}):
        rs = [r for r in rows if r["policy"] == pol]
        ph = np.array([r["physics"]["return"] for r in rs])
        sy = np.array([r["symbolic"]["return"] for r in rs])
        rel = np.abs(ph - sy) / np.maximum(np.abs(sy), 1e-9)
        steps = sum(r["physics"]["steps"] for r in rs)
        out[pol] = {
            "episodes": len(rs),
            "mean_return_physics": float(ph.mean()), "mean_return_symbolic": float(sy.mean()),
            "mean_return_rel_diff": float(abs(ph.mean() - sy.mean()) / max(abs(sy.mean()), 1e-9)),
            "episodes_within_5pct": int((rel <= 0.05).sum()),
            "truncated_above_symbolic": int(sum(1 for r in rs if r["physics"]["truncated_by_physics"]
                                                and r["physics"]["return"] > r["symbolic"]["return"] + 1e-9)),
            "failure_steps_per_step": sum(r["physics"]["failure_steps"] for r in rs) / max(steps, 1),
            "safety_events": sum(r["metrics"]["safety_events"] for r in rs),
            "max_penetration_m": max(r["metrics"]["max_penetration_m"] for r in rs),
            "transfers": sum(r["metrics"]["transfers"] for r in rs),
            "transfers_with_gap": sum(r["metrics"]["transfers_with_gap"] for r in rs),
            "weld_steps": sum(r["metrics"]["weld_steps"] for r in rs),
            "weld_steps_no_contact": sum(r["metrics"]["weld_steps_no_contact"] for r in rs),
            "weld_steps_palm_down": sum(r["metrics"]["weld_steps_palm_down"] for r in rs),
            "weld_steps_palm_down_unpinched": sum(r["metrics"]["weld_steps_palm_down_unpinched"] for r in rs),
            "built_agrees_episodes": sum(1 for r in rs if r["metrics"]["built_agrees"]),
            "boxbox_contacts_dropped": sum(r["metrics"].get("boxbox_contacts_dropped", 0) for r in rs),
            "boxbox_penetrating_dropped": sum(r["metrics"].get("boxbox_penetrating_dropped", 0) for r in rs),
            "finished_parts": sum(r["metrics"]["finished_parts"] for r in rs),
            "parts_standing_after_1s": sum(r["metrics"]["parts_standing_after_1s"] for r in rs),
            "max_wall_s": max(r["wall_s"] for r in rs), "mean_wall_s": float(np.mean([r["wall_s"] for r in rs])),
            # CPU seconds of the process: less dependent on the other jobs of a shared box than wall time
            "max_cpu_s": max(r.get("cpu_s", 0.0) for r in rs), "mean_cpu_s": float(np.mean([r.get("cpu_s", 0.0) for r in rs])),
            "load_avg_range": [min(r["load_avg"][0] for r in rs), max(r["load_avg"][1] for r in rs)],
            # CPU per step of robosuite's Lift before each episode (common.speed_reference): the box's speed then
            "reference_step_s_range": [min(r.get("reference_step_s", 0.0) for r in rs),
                                       max(r.get("reference_step_s", 0.0) for r in rs)],
            "deepest_by_kind_m": deepest_by_kind(rs),
            "refusals_handed_back": sum(r["metrics"].get("refusals_handed_back", 0) for r in rs),
            "refusals_pushed_in_contact": sum(r["metrics"].get("refusals_pushed_in_contact", 0) for r in rs),
            "push_force_n": push_force(rs),
            "safety_pairs": sorted({p for r in rs for p in r["metrics"]["safety_pairs"]}),
        }
    return out


def push_force(rs) -> list:
    """h2's contact force on a refused block during its push back: [min, mean over control steps, max] (N)."""
    got = [(r["metrics"]["push_force_n"], r["metrics"]["push_steps"]) for r in rs if r["metrics"].get("push_steps")]
    if not got:
        return [0.0, 0.0, 0.0]
    n = sum(k for _, k in got)
    return [min(f[0] for f, _ in got), sum(f[1] * k for f, k in got) / n, max(f[2] for f, _ in got)]


def deepest_by_kind(rs) -> dict:
    out: dict = {}
    for r in rs:
        for k, v in r["metrics"].get("deepest_by_kind_m", {}).items():
            out[k] = max(out.get(k, 0.0), v)
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def must_show(summary: dict) -> None:
    """One line per must-show figure of issue 10, per policy."""
    for pol, s in summary.items():
        n = s["episodes"]
        print(f"[{pol}] {n} episodes: transfers with a gap {s['transfers_with_gap']} of {s['transfers']}; "
              f"welded steps without contact {s['weld_steps_no_contact']}, palm down {s['weld_steps_palm_down']} "
              f"(without fingers around the block {s['weld_steps_palm_down_unpinched']}) "
              f"of {s['weld_steps']}; finished parts standing after 1 s {s['parts_standing_after_1s']}/{s['finished_parts']}; "
              f"deepest penetration {1000 * s['max_penetration_m']:.1f} mm; human-robot contacts {s['safety_events']}; "
              f"failure steps {100 * s['failure_steps_per_step']:.2f}%; returns within 5% {s['episodes_within_5pct']}/{n} "
              f"(mean {s['mean_return_physics']:.2f} vs symbolic {s['mean_return_symbolic']:.2f}); truncated above "
              f"symbolic {s['truncated_above_symbolic']}; box-box contacts dropped {s['boxbox_contacts_dropped']} "
              f"({s['boxbox_penetrating_dropped']} penetrating); wall {s['mean_wall_s']:.1f} s mean, "
              f"{s['max_wall_s']:.1f} s max "
              f"(CPU {s['mean_cpu_s']:.1f} s mean, {s['max_cpu_s']:.1f} s max) "
              f"at load {s['load_avg_range'][0]:.1f}-{s['load_avg_range'][1]:.1f}", flush=True)
        f = s["push_force_n"]
        print(f"[{pol}] refusals handed back {s['refusals_handed_back']}, pushed back by h2's palm in contact "
              f"{s['refusals_pushed_in_contact']}; push force {f[0]:.1f} / {f[1]:.1f} / {f[2]:.1f} N (min / mean / max)",
              flush=True)
        print(f"[{pol}] deepest by kind (mm):", {k: round(1000 * v, 1) for k, v in s["deepest_by_kind_m"].items()}, flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tasks", type=int, default=20)
    ap.add_argument("--task-seed", type=int, default=0)
    ap.add_argument("--split", default="train")
    ap.add_argument("--policies", default="oracle,random")
    ap.add_argument("--out", default="benchmarks/results/physics_real_v3.json")
    ap.add_argument("--only", default="", help="comma-separated task indices to play (the same draws; default: all), "
                    "e.g. to re-time one episode on two commits side by side")
    args = ap.parse_args(argv)
    only = {int(k) for k in args.only.split(",") if k.strip()}
    if any(k < 0 or k >= args.tasks for k in only):
        ap.error(f"--only {args.only}: task indices must lie in 0..{args.tasks - 1} (--tasks {args.tasks})")
    dist = TaskDistribution.default()
    rng = np.random.default_rng(args.task_seed)
    tasks = [dist.sample(rng, args.split) for _ in range(args.tasks)]
    rows = []
    flags = physics_flags()  # the act and body switches (HHRC_FINGERS, HHRC_FUMBLE, ...) this run played with
    for k, task in enumerate(tasks):
        if only and k not in only:
            continue
        for pol in args.policies.split(","):
            sym = gym.make("hhrc/BuildSymbolic-v0", task=task)
            s = play(sym, POLICIES[pol](), seed=k)
            sym.close()
            reference = speed_reference()  # (not timed) the box's speed now: CPU s a step of robosuite's Lift
            phys = gym.make("hhrc/Build-v0", task=task)
            box_collision.reset_counts()  # (untimed) the guard's counts are per episode
            load0 = os.getloadavg()[0]
            t0, c0 = time.perf_counter(), time.process_time()
            refusals = watch_refusals(phys)
            p = play(phys, POLICIES[pol](), seed=k)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            dropped, penetrating, deepest_dropped = box_collision.dropped_contacts()  # impossible box-box contacts
            m = {**physics_metrics(phys), **refusal_metrics(refusals), "boxbox_contacts_dropped": dropped,
                 "boxbox_penetrating_dropped": penetrating, "boxbox_deepest_dropped_m": deepest_dropped}
            phys.close()
            rows.append({"task": k, "name": task.name, "policy": pol, "physics": p, "symbolic": s,
                         "metrics": m, "wall_s": wall, "cpu_s": cpu, "reference_step_s": reference,
                         "load_avg": [load0, os.getloadavg()[0]]})
            print(k, pol, p, s["return"], {key: m[key] for key in ("safety_events", "max_penetration_m",
                  "transfers_with_gap", "weld_steps_no_contact", "weld_steps_palm_down", "weld_steps_palm_down_unpinched", "built_agrees",
                  "finished_parts", "parts_standing_after_1s")}, f"{wall:.1f}s", flush=True)
            report({"command": " ".join(["bench_physics_real.py"] + (sys.argv[1:] if argv is None else argv)), "machine": "2-core CPU box, no GPU",
                    "args": vars(args), "flags": flags, "summary": summarize(rows), "episodes": rows}, args.out, leave_out=("episodes", "summary"))
    must_show(summarize(rows))


if __name__ == "__main__":
    main()
