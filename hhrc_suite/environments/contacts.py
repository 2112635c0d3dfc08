"""Contact monitoring: human-robot contacts as safety events, and the deepest penetration.

Read from MuJoCo's contact list after the last physics substep of every control step (what the
simulation shows at the control rate). A *safety event* is a contact between any geom of a human
hand (palm, fingers, thumb, wrist, forearm) and any geom of the robot (arm, gripper, mount), with
its normal force (``mujoco.mj_contactForce``) in newtons and its penetration in metres.
"""

from __future__ import annotations

import mujoco
import numpy as np

from hhrc_suite.robosuite_internals import mj_data, mj_model


def hold_still(env, steps: int, after_substep) -> None:
    """robosuite ``env`` holds its arm still (zero action, gripper open) for ``steps`` control steps and calls
    ``after_substep()`` after every MuJoCo substep (a wrapper on the sim's ``step2``: robosuite's own loop runs the
    substeps), for probes of what a contact does between control steps."""
    sim, step2 = env.sim, env.sim.step2

    def watched():
        step2()
        after_substep()

    hold = np.zeros(env.action_dim)
    hold[-1] = -1.0
    sim.step2 = watched
    try:
        for _ in range(steps):
            env.step(hold)
    finally:
        sim.step2 = step2


def subtree_geoms(model, root_body_id: int) -> np.ndarray:
    """Ids of every geom on a body whose tree root (child of the world) is ``root_body_id``'s root."""
    root = model.body_rootid[root_body_id]
    return np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)


class ContactMonitor:
    """Per control step: human-robot contacts (safety events) and the deepest penetration.

    Args:
        sim: robosuite's sim.
        robot_root_body (str): the robot's root body (``robot_model.root_body``).
        hand_bodies (dict): hand name -> body id of that hand.
    """

    def __init__(self, sim, robot_root_body: str, hand_bodies: dict):
        m = mj_model(sim)
        self.sim = sim
        self.robot_geom = np.zeros(m.ngeom, bool)
        self.robot_geom[subtree_geoms(m, m.body(robot_root_body).id)] = True
        self.hand_of_geom = np.full(m.ngeom, -1)
        self.hand_names = list(hand_bodies)
        for k, b in enumerate(hand_bodies.values()):
            self.hand_of_geom[m.geom_bodyid == b] = k
        self._f6 = np.zeros(6)
        # a coarse kind per geom for the deepest contact by body pair: robot, h1, h2, block, table
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
        self.kind = np.array([
            "robot" if self.robot_geom[g] else self.hand_names[self.hand_of_geom[g]] if self.hand_of_geom[g] >= 0
            else "block" if names[g].startswith("block") else "table" if names[g].startswith("table") else "other"
            for g in range(m.ngeom)
        ])

    def scan(self) -> tuple[list[dict], float]:
        """(safety events now, deepest penetration now in m, >= 0)."""
        m, d = mj_model(self.sim), mj_data(self.sim)
        n = d.ncon
        if n == 0:
            return [], 0.0
        g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
        dist = d.contact.dist[:n]
        deepest = float(max(0.0, -dist.min()))
        h1, h2 = self.hand_of_geom[g1], self.hand_of_geom[g2]
        hit = ((h1 >= 0) & self.robot_geom[g2]) | ((h2 >= 0) & self.robot_geom[g1])
        events = []
        for i in np.flatnonzero(hit):
            mujoco.mj_contactForce(m, d, int(i), self._f6)
            hand, robot = (g1[i], g2[i]) if h1[i] >= 0 else (g2[i], g1[i])
            events.append({
                "hand": self.hand_names[self.hand_of_geom[hand]],
                "human_geom": mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(hand)),
                "robot_geom": mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(robot)),
                "force_n": float(abs(self._f6[0])),
                "penetration_m": float(max(0.0, -dist[i])),
            })
        return events, deepest

    def depth_by_kind(self, at_least: float = 0.0) -> dict:
        """Deepest penetration now (m) per pair of geom kinds ("block|table", "h1|robot", ...), of the
        contacts deeper than ``at_least``."""
        d = mj_data(self.sim)
        n = d.ncon
        out: dict = {}
        if n == 0:
            return out
        deep = np.flatnonzero(-d.contact.dist[:n] > at_least)
        for i in deep:
            a, b = sorted((str(self.kind[d.contact.geom1[i]]), str(self.kind[d.contact.geom2[i]])))
            key = f"{a}|{b}"
            out[key] = max(out.get(key, 0.0), float(-d.contact.dist[i]))
        return out

    def deepest_pair(self) -> tuple[float, str, str]:
        """The deepest contact now: (penetration m, geom name, geom name); (0, '', '') with none."""
        m, d = mj_model(self.sim), mj_data(self.sim)
        n = d.ncon
        if n == 0:
            return 0.0, "", ""
        i = int(np.argmin(d.contact.dist[:n]))
        name = lambda g: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, int(g)) or f"geom{int(g)}"  # noqa: E731
        return float(max(0.0, -d.contact.dist[i])), name(d.contact.geom1[i]), name(d.contact.geom2[i])


def geom_ids(sim, names) -> list[int]:
    return [sim.model.geom_name2id(n) for n in names]


def gap_and_force(sim, geoms_a, geoms_b, distmax: float = 0.1) -> tuple[float, float]:
    """(smallest signed distance in m between two geom sets, capped at ``distmax``; total normal
    contact force in N between them now). A distance <= 0 means they touch."""
    m, d = mj_model(sim), mj_data(sim)
    gap = distmax
    for a in geoms_a:
        for b in geoms_b:
            gap = min(gap, float(mujoco.mj_geomDistance(m, d, int(a), int(b), distmax, None)))
    return gap, contact_force(sim, geoms_a, geoms_b)


def contact_force(sim, geoms_a, geoms_b) -> float:
    """Total normal contact force (N) between two geom sets now, from the sim's contact list."""
    m, d = mj_model(sim), mj_data(sim)
    n = d.ncon
    if n == 0:
        return 0.0
    sa, sb = np.zeros(m.ngeom, bool), np.zeros(m.ngeom, bool)
    sa[[int(g) for g in geoms_a]] = True
    sb[[int(g) for g in geoms_b]] = True
    g1, g2 = d.contact.geom1[:n], d.contact.geom2[:n]
    force, f6 = 0.0, np.zeros(6)
    pair = (sa[g1] & sb[g2]) | (sb[g1] & sa[g2])
    for i in np.flatnonzero(pair):  # summed in contact order, as a loop over all contacts would
        mujoco.mj_contactForce(m, d, int(i), f6)
        force += abs(float(f6[0]))
    return force
