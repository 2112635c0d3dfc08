"""The deep block|block contact that MuJoCo's sleeping islands produce in a two-block stack (docs/physics.md,
sixteenth session).

    HHRC_BOXBOX_GUARD=0 HHRC_SLEEP=1 python sleep_contact_probe.py  # 42.89 mm deep at substep 79 (MuJoCo 3.9.0)
    python sleep_contact_probe.py                   # the default (sleep on, guarded): 0.38 mm, 4 contacts dropped
    HHRC_SLEEP=0 python sleep_contact_probe.py      # sleep off: 0.38 mm, none dropped
    HHRC_SLEEP=0 HHRC_BOXBOX_GUARD=0 python sleep_contact_probe.py --hold-until 54  # block 0 held through substep 54

As in ``tests/test_block_landing.py``'s first case: after a reset of ``HHRCBuild`` (Panda, two-towers, seed 0)
block 0 is put on the table and block 1 6 cm above it, faces aligned, and the arm holds still for 10 control
steps. Prints every substep with a contact deeper than ``--report-mm`` (its geoms, depth, point) and, each
substep, whether blocks 0 and 1 are awake, so that a deep contact can be told from a block really sinking (the
gap between the blocks' faces is printed beside it).
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np
import robosuite

import hhrc_suite  # noqa: F401  (registers the environments)
from hhrc_suite.environments.contacts import hold_still
from hhrc_suite.environments.flags import physics_flags
from hhrc_suite.environments.symbolic import as_spec
from hhrc_suite.models import box_collision
from hhrc_suite.models.arenas import TABLE_TOP_Z
from hhrc_suite.models.blocks import BLOCK_HALF_SIZE
from hhrc_suite.robosuite_internals import mj_data, mj_model


def probe(hold_until: int, report_mm: float, control_steps: int = 10) -> float:
    env = robosuite.make("HHRCBuild", robots="Panda", task=as_spec("two-towers"), seed=0)
    env.reset()
    sim, m, d = env.sim, mj_model(env.sim), mj_data(env.sim)
    p0 = env.scene.block_pos(0)
    p0[2] = TABLE_TOP_Z + BLOCK_HALF_SIZE
    start = p0 + np.array([0.0, 0.0, 2 * BLOCK_HALF_SIZE + 0.06])
    joints = [env.scene.blocks[i].joints[0] for i in (0, 1)]
    for joint, pos in zip(joints, (p0, start)):
        sim.data.set_joint_qpos(joint, [*pos, 1, 0, 0, 0])
        sim.data.set_joint_qvel(joint, np.zeros(6))
    sim.forward()
    bodies = env.scene.block_body_ids[:2]
    substep, deepest = [0], [0.0]

    def watched():
        substep[0] += 1
        if substep[0] <= hold_until:  # block 0 held where it was put (what a sleeping block does)
            sim.data.set_joint_qpos(joints[0], [*p0, 1, 0, 0, 0])
            sim.data.set_joint_qvel(joints[0], np.zeros(6))
        for j in range(d.ncon):
            c = d.contact[j]
            deepest[0] = max(deepest[0], -float(c.dist))
            if -c.dist * 1000 > report_mm:
                names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in (c.geom1, c.geom2)]
                gap = env.scene.block_pos(1)[2] - env.scene.block_pos(0)[2] - 2 * BLOCK_HALF_SIZE
                awake = [int(d.body_awake[b]) for b in bodies]
                print(f"substep {substep[0]}: {names[0]}|{names[1]} {-1000 * c.dist:.2f} mm deep at "
                      f"{np.round(c.pos, 4).tolist()}; faces {1000 * gap:.2f} mm apart; blocks 0, 1 awake {awake}")

    try:
        hold_still(env, control_steps, watched)
    finally:
        env.close()
    return deepest[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold-until", type=int, default=0, help="hold block 0 at its pose through this substep")
    ap.add_argument("--report-mm", type=float, default=3.0)
    a = ap.parse_args()
    deepest = probe(a.hold_until, a.report_mm)
    dropped, _, deepest_dropped = box_collision.dropped_contacts()
    print(f"physics flags {physics_flags()}; mujoco {mujoco.__version__}; deepest contact {1000 * deepest:.2f} mm; "
          f"box-box guard {box_collision.status()}, {dropped} contacts dropped "
          f"(deepest {1000 * deepest_dropped:.2f} mm)")


if __name__ == "__main__":
    main()
