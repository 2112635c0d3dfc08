"""What two parts of a ``hhrc/Build-v0`` control step cost, measured side by side in one process (ratios hold on a
box whose speed drifts by a quarter from one minute to the next, as this 2-core one does).

    python benchmarks/bench_build_step_parts.py [--blocks 10] [--block 100] [--out results/build_step_parts.json]

1. The homing joint PD at a control step: arm_homing's ``joint_pd_torques`` (the arm's indices looked up by name each
   call) against lean_control's ``JointPD`` (HHRCBuild's ``drive_arm_joints`` since 2026-12-25), same torques.
2. A whole control step of ``HHRCBuild`` holding still (arm homing in joint space, as while the humans act) with
   robosuite's robot observables enabled against disabled (``BuildEnv`` disables them: nothing in the gym body
   reads them).

Each pair runs in alternating blocks of ``--block`` calls; the medians of the blocks are printed with the ratio and
the saving per call, so a table's episode saving is the saving times its count of such calls.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
import robosuite
from common import report  # noqa: E402  (benchmarks/ is on sys.path when run as a script)

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.arm_homing import joint_pd_torques
from hhrc_suite.environments.lean_control import JointPD


def alternate(a, b, blocks: int, block: int, before=(None, None)) -> tuple[float, float]:
    """Median CPU seconds per call of ``a()`` and of ``b()``, run in alternating blocks of ``block`` calls; ``before``:
    what to call (untimed) ahead of each block of ``a`` and of ``b``."""
    ta, tb = [], []
    for _ in range(blocks):
        for f, out, setup in ((a, ta, before[0]), (b, tb, before[1])):
            if setup is not None:
                setup()
            c = time.process_time()
            for _ in range(block):
                f()
            out.append((time.process_time() - c) / block)
    return statistics.median(ta), statistics.median(tb)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=10, help="alternating blocks per pair")
    ap.add_argument("--block", type=int, default=100, help="calls per block (the first steps after a toggle cost more)")
    ap.add_argument("--out", default="")
    args = ap.parse_args(argv)
    if args.blocks < 1 or args.block < 1:
        ap.error("--blocks and --block must be at least 1")
    env = robosuite.make("HHRCBuild", robots="Panda", task="two-towers", seed=0, has_renderer=False,
                         has_offscreen_renderer=False, use_camera_obs=False, ignore_done=True)
    env.reset()
    robot, target = env.robots[0], env.arm_qpos()
    pd = JointPD(env.sim, robot)
    by_name, lean = alternate(lambda: joint_pd_torques(env.sim, robot, target), lambda: pd(target),
                              args.blocks, args.block * 10)
    env.arm_joint_target = target  # hold at home in joint space, as the arm does while the humans act
    hold = np.zeros(env.action_dim)
    hold[-1] = -1.0
    names = sorted(env.observation_names)

    def observables(on: bool):
        for n in names:
            env.modify_observable(n, "enabled", on)

    def step():
        env.step(hold)

    with_obs, without_obs = alternate(step, step, args.blocks, args.block,
                                      before=(lambda: observables(True), lambda: observables(False)))
    result = {
        "command": " ".join(["bench_build_step_parts.py"] + (sys.argv[1:] if argv is None else argv)),
        "machine": "2-core CPU box, no GPU",
        "joint_pd_by_name_us": 1e6 * by_name, "joint_pd_lean_us": 1e6 * lean, "joint_pd_saving_us": 1e6 * (by_name - lean),
        "control_step_observables_on_ms": 1e3 * with_obs, "control_step_observables_off_ms": 1e3 * without_obs,
        "control_step_saving_ms": 1e3 * (with_obs - without_obs),
        "observables_off_over_on": without_obs / with_obs,
    }
    report(result, args.out or None)


if __name__ == "__main__":
    main()
