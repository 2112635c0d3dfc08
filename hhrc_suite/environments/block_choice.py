"""Which block of a color ``hhrc/Build-v0``'s robot goes for, and with which grasp (``BuildEnv``'s, one per episode).

A step with a legal color picks the block of that color with the fewest failed tries from where it lies, then not
cramped, upright, nearest to the gripper (:meth:`BlockChooser.choose`); its grasp is the face-aligned one whose open
fingers and hand keep the most room to the other blocks and to h1's fingers (:meth:`BlockChooser.grasp_yaw`, with
``grasp_room``'s turned and shifted grasps where a face grasp is cramped).
"""

from __future__ import annotations

import numpy as np

from hhrc_suite.environments.block_state import ROBOT_SIDE
from hhrc_suite.environments.grasp_room import block_square, rect_corners, roomier_grasp

# footprint of the Panda hand + link 7 (the parts at h1's finger height while the gripper is over a
# block) around the grip site, in m along the fingers' closing axis and across it (to its left)
HAND_ALONG = np.linspace(-0.10, 0.10, 9)
HAND_ACROSS = np.array([-0.065, -0.04, -0.015, 0.01])
CRAMPED = 0.002  # m: finger room below which a pick mostly fails (an open finger lands on a neighbour)
ROOMY = 0.04  # m: room (fingers, hand to h1's fingers) beyond which the smaller wrist turn is preferred
# a block this near the robot's pedestal (xy from its axis) is taken with the smaller wrist turn (<= 45 deg)
# while that grasp's room is above -NEAR_PEDESTAL_ROOM: random task 4's block 7 (36.6 cm from the axis)
# taken with a 62 deg turn had the OSC swing the arm 10 cm back while lowering (joint 5 turned instead of
# joint 7), the Panda's hand 3.6 mm into its own pedestal (pick:blocked); the 28 deg turn (room -2.5 mm)
# picked it with 0.5 mm on the neighbour
NEAR_PEDESTAL = 0.38
NEAR_PEDESTAL_ROOM = 0.005
H1_GEOM_HALF = 0.012  # m: h1's hand geoms as squares this big around their centers (finger room)
MOVED = 0.015  # m: a block whose pick failed counts as a new try once it lies this far from where it was


class BlockChooser:
    """Block and grasp choice for one episode of ``env`` (an ``HHRCBuild``) with the arm ``arm`` (an ``ArmHandle``);
    ``failed_picks`` maps a block to (failed tries, where it lay then): the step that fails a pick records it."""

    def __init__(self, env, arm):
        self.env, self.arm = env, arm
        self.failed_picks: dict[int, tuple[int, np.ndarray]] = {}
        m = env.sim.model  # (one chooser per episode: a hard reset's new model comes with a new chooser)
        self._pedestal_gid = next((g for g in range(m.ngeom) if (m.geom_id2name(g) or "").endswith("pedestal_col")), -1)

    def record_failure(self, i: int, xy) -> None:
        """Block ``i``'s pick from ``xy`` failed once more (a try counts again from 0 once the block moved)."""
        self.failed_picks[i] = (self.failed_tries(i, xy) + 1, xy)

    def failed_tries(self, i: int, pos) -> int:
        """How often the robot failed to hand block ``i`` over from where it lies now (0 once it moved)."""
        n, xy = self.failed_picks.get(i, (0, None))
        if n and np.linalg.norm(np.asarray(pos)[:2] - xy) > MOVED:
            del self.failed_picks[i]
            return 0
        return n

    def choose(self, color: int) -> int | None:
        """The block of ``color`` to pick: fewest failed tries from where it lies (a greedy policy asks
        for the same color again after a failure, and the same badly placed block failed again and
        again), then not cramped (grasp clearance), upright, nearest to the gripper."""
        e = self.env
        pos = e.blocks_pos()
        eef = self.arm.eef_pos
        best, best_key = None, None
        for i in np.flatnonzero((e.block_color_ids == color) & (e.block_state == ROBOT_SIDE)):
            if not e.in_reach(pos[i]):
                continue
            upright = pos[i][2] < 0.8 + 0.03
            cramped = self.grasp_yaw(int(i), refine=False)[1] < CRAMPED  # face grasps' room, as CRAMPED was measured
            key = (self.failed_tries(int(i), pos[i]), cramped, not upright, float(np.linalg.norm(pos[i][:2] - eef[:2])))
            if best_key is None or key < best_key:
                best, best_key = int(i), key
        return best

    def grasp_yaw(self, i: int, other: bool = False, refine: bool = True) -> tuple[float, float, np.ndarray]:
        """Grasp yaw for block ``i``: of the cube's two distinct face-aligned grasps, each taken with
        the smaller wrist turn from the gripper's yaw (the wrist starts from home every step), the
        one whose open fingers and hand keep the most room to the other blocks and to h1's fingers
        (the hand is long along its closing axis: sideways it would knock a neighbour or catch on
        h1's hand while lifting). ``other``: the other of the two (a retry after a failed pick: the
        same grasp from the same spot failed the same way again and again). Returns (yaw, finger room, grasp
        point offset (3,) from the block's center): a cramped face grasp turned and moved by :func:`roomier_grasp`
        (``refine``; else the face grasps only)."""
        from hhrc_suite.controllers import fold_yaw, object_yaw

        e, h = self.env, self.arm
        base = fold_yaw(object_yaw(e.scene.block_xmat(i)), h.yaw())
        # closing axis of the gripper, as an angle relative to h.yaw()
        g = h.gripper.important_geoms
        m, d = e.sim.model, e.sim.data
        pl = d.geom_xpos[m.geom_name2id(g["left_fingerpad"][0])]
        pr = d.geom_xpos[m.geom_name2id(g["right_fingerpad"][0])]
        off = float(np.arctan2(pl[1] - pr[1], pl[0] - pr[0])) - h.yaw()
        pos = e.blocks_pos()
        c = pos[i][:2]
        squares = [block_square(pos[j], e.scene.block_xmat(j)) for j in range(len(pos))
                   if j != i and e.block_state[j] == ROBOT_SIDE and pos[j][2] < 0.9]
        h1_geoms = np.array([d.geom_xpos[m.geom_name2id(n)][:2] for n in e.h1.hand_geoms])
        squares += [rect_corners(g, [1.0, 0.0], H1_GEOM_HALF, H1_GEOM_HALF) for g in h1_geoms]
        options = []
        # the two-finger grasp is symmetric under a half turn: base + 90 deg and base - 90 deg are the
        # same grasp, so of those only the smaller wrist turn counts (<= 90 deg; the larger one, up
        # to 135 deg, drove the Panda's joint 7 into its limit, the OSC then swung the whole arm
        # sideways and the fingers knocked the block away before the descent)
        turn0 = base - h.yaw()
        alt = base + (np.pi / 2 if turn0 <= 0 else -np.pi / 2)
        for face in (base, alt):
            a = np.array([np.cos(face + off), np.sin(face + off)])
            # open fingers' footprints against neighbours' (and h1's hand geoms'); a cramped face grasp turned and moved
            kw = {"wrist": face - h.yaw() if self.near_pedestal(c) else None} if refine else {"want": -np.inf}
            turn, shift, clear = roomier_grasp(c, a, squares, h.spec.open_width, **kw)  # (grasp_room; bounded near the pedestal)
            yaw = face + turn
            a = np.array([np.cos(yaw + off), np.sin(yaw + off)])
            # the hand and the last link over the block at h1's finger height: a rectangle off-center
            # to one side of the closing axis (h1's fingers next to it stop the approach: pick:timeout)
            b = np.array([-a[1], a[0]])
            foot = c + shift + HAND_ALONG[:, None, None] * a + HAND_ACROSS[None, :, None] * b
            h1_clear = float(np.min(np.linalg.norm(foot.reshape(-1, 1, 2) - h1_geoms[None], axis=2))) if len(h1_geoms) else 1.0
            clear = min(clear, h1_clear - H1_GEOM_HALF)
            key = min(clear, ROOMY) - 0.001 * (face != base)  # beyond ROOMY room is enough: prefer less wrist turn
            options.append((key, float(yaw), float(clear), (float(shift[0]), float(shift[1]), 0.0)))
        if self.near_pedestal(c) and options[0][2] >= -NEAR_PEDESTAL_ROOM:
            options[1] = (options[1][0] - 1.0,) + options[1][1:]
        options.sort(reverse=True)
        _, yaw, clear, shift = options[1 if other else 0]
        return yaw, clear, np.array(shift)

    def near_pedestal(self, xy) -> bool:
        """Whether ``xy`` lies within NEAR_PEDESTAL of the axis of the robot's pedestal (its mount's geom)."""
        if self._pedestal_gid < 0:
            return False
        axis = self.env.sim.data.geom_xpos[self._pedestal_gid][:2]
        return float(np.linalg.norm(np.asarray(xy)[:2] - axis)) < NEAR_PEDESTAL

    def block_info(self, i: int) -> dict:
        """Where block ``i`` lies when the robot goes for it (for failure diagnosis)."""
        e = self.env
        pos = e.blocks_pos()
        xmat = e.scene.block_xmat(i)
        others = [np.linalg.norm(pos[j][:2] - pos[i][:2]) for j in range(len(pos)) if j != i and e.block_state[j] == ROBOT_SIDE]
        return {
            "index": int(i),
            "pos": [round(float(x), 4) for x in pos[i]],
            "tilt_deg": float(np.degrees(np.arccos(min(1.0, float(np.max(np.abs(xmat[2, :]))))))),
            "nearest_m": float(min(others)) if others else None,
        }
