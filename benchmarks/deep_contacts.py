"""Which act made a deep contact? One episode of hhrc/Build-v0, every control step whose deepest contact
is over ``--at-least`` mm printed with the human script and stage running then and the geom pair.

    cd benchmarks && nice -n 19 ../.venv/bin/python deep_contacts.py --task-seed 2 --task 6 --policy random

Task ``--task`` of the default distribution's ``--split`` sampled with ``--task-seed``, seed ``--task``:
the same episode as that row of ``bench_physics_real.py`` (same sampling, same seeds). With ``--pair A B``
(geom names) it also prints every contact of that pair at those steps, from MuJoCo's contact list, with its
depth and normal: how the tenth session told a phantom box-box contact (google-deepmind/mujoco#3476) from a
real one.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import mujoco
import numpy as np
from bench_physics_real import POLICIES, play  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.tasks.distribution import TaskDistribution


def stage_now(e) -> tuple:
    s = e.script
    if s is None or s.done:
        return None, None, None
    return s.name, s.stage_name, s.block


def pair_contacts(e, a: str, b: str) -> list:
    """(depth mm, normal, position) of every contact between geoms ``a`` and ``b`` now."""
    m, d = e.sim.model._model, e.sim.data._data
    ids = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in (a, b)}
    out = []
    for k in range(d.ncon):
        c = d.contact[k]
        if {int(c.geom1), int(c.geom2)} == ids:
            out.append((round(-1000 * float(c.dist), 2), np.round(c.frame[:3], 3).tolist(), np.round(c.pos, 4).tolist()))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task-seed", type=int, default=0)
    ap.add_argument("--task", type=int, default=0)
    ap.add_argument("--split", default="train")
    ap.add_argument("--policy", default="random", choices=sorted(POLICIES))
    ap.add_argument("--at-least", type=float, default=2.5, help="mm")
    ap.add_argument("--pair", nargs=2, metavar=("GEOM_A", "GEOM_B"))
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.task_seed)
    task = [TaskDistribution.default().sample(rng, args.split) for _ in range(args.task + 1)][-1]
    env = gym.make("hhrc/Build-v0", task=task)
    rows = []

    def hook(e):
        depth = 1000 * e.penetrations[-1]
        if depth > args.at_least:
            depth_now, g1, g2 = e.contact_monitor.deepest_pair()
            rows.append((int(e.timestep), *stage_now(e), round(depth, 2), g1, g2))
            print(*rows[-1], flush=True)
            if args.pair:
                for c in pair_contacts(e, *args.pair):
                    print("   ", *c, flush=True)

    env.unwrapped.on_control_step = hook
    result = play(env, POLICIES[args.policy](), seed=args.task)
    env.close()
    print(f"task {args.task} of task seed {args.task_seed} ({task.name}), {args.policy}: {result}; "
          f"{len(rows)} control steps over {args.at_least} mm")


if __name__ == "__main__":
    main()
