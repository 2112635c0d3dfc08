"""The HHRC arena: one table shared by the robot (-x end) and two human hands (+x end).

Layout (world frame, meters; table top at z = 0.8, table center at x = y = 0):

- robot base: robosuite's default for a table of length 0.8 (Panda at x = -0.56);
- robot block area: ``ROBOT_BLOCK_AREA_CENTER`` +- ``ROBOT_BLOCK_AREA_HALF`` (blue patch);
- handover spot: ``HANDOVER_POS`` is h1's palm center (hand frame origin), 14 cm above the
  table, palm surface 1.1 cm higher (orange disk below it marks the spot);
- h2's build area (green patch) at ``BUILD_AREA_CENTER``, out of the robot's reach, with one
  marked place per part of the structure (a tower per sub-goal; darker squares,
  ``build_slot_positions``); ``part_block_position`` gives the k-th block of a part.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from robosuite.models.arenas import TableArena
from robosuite.utils.mjcf_utils import array_to_string
import xml.etree.ElementTree as ET

from hhrc_suite.models.blocks import BLOCK_HALF_SIZE

ASSET_DIR = Path(__file__).resolve().parent / "assets"

TABLE_FULL_SIZE = (0.8, 1.2, 0.05)
TABLE_OFFSET = (0.0, 0.0, 0.8)
TABLE_TOP_Z = TABLE_OFFSET[2]

ROBOT_BLOCK_AREA_CENTER = (-0.15, 0.0)
ROBOT_BLOCK_AREA_HALF = (0.09, 0.18)

HANDOVER_POS = (0.08, -0.20, 0.94)  # h1's hand frame origin (palm center) at the handover
H1_YAW = np.deg2rad(160.0)  # h1's fingers point back toward the robot, a little inward
H2_REST_POS = (0.22, 0.06, 1.00)  # h2's hand, waiting beside its build area (its forearm clear of the towers)
H2_YAW = np.deg2rad(-155.0)

BUILD_AREA_CENTER = (0.27, 0.38)
BUILD_SLOT_PITCH = 0.11  # m between the places of two parts (h2's palm-down hand fits between towers)
BUILD_SLOTS_PER_ROW = 4


def build_slot_positions(n_slots: int, center=BUILD_AREA_CENTER) -> np.ndarray:
    """World positions (n, 3) of block centers in h2's build slots: rows of 4 along y."""
    if n_slots < 0:
        raise ValueError(f"number of build slots must be >= 0, got {n_slots}")
    pos = np.zeros((n_slots, 3))
    n_rows = max(1, int(np.ceil(n_slots / BUILD_SLOTS_PER_ROW)))
    for i in range(n_slots):
        row, col = divmod(i, BUILD_SLOTS_PER_ROW)
        n_cols = min(BUILD_SLOTS_PER_ROW, n_slots - row * BUILD_SLOTS_PER_ROW)
        pos[i, 0] = center[0] + (row - (n_rows - 1) / 2) * BUILD_SLOT_PITCH
        pos[i, 1] = center[1] + (col - (n_cols - 1) / 2) * BUILD_SLOT_PITCH
        pos[i, 2] = TABLE_TOP_Z + BLOCK_HALF_SIZE
    return pos


def part_block_position(floor_pos, level: int) -> np.ndarray:
    """Center of the ``level``-th block (0: on the table) of a tower standing on ``floor_pos``."""
    p = np.array(floor_pos, float)
    p[2] = TABLE_TOP_Z + BLOCK_HALF_SIZE + 2 * BLOCK_HALF_SIZE * int(level)
    return p


def look_at_xyaxes(pos, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """MuJoCo camera ``xyaxes`` for a camera at ``pos`` looking at ``target``."""
    pos, target, up = (np.asarray(v, float) for v in (pos, target, up))
    z = pos - target
    z /= np.linalg.norm(z)  # a MuJoCo camera looks along its -z
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.concatenate([x, y])


class HHRCArena(TableArena):
    """Table arena with the robot's block area, the handover spot and h2's build area.

    Args:
        n_build_slots (int): places to mark in the build area (one per part, i.e. sub-goal).
        table_full_size, table_friction, table_offset: as in robosuite's TableArena.
        handover_pos (3-tuple): h1's palm center at the handover (marks the spot on the table).
    """

    def __init__(
        self,
        n_build_slots: int = 0,
        table_full_size=TABLE_FULL_SIZE,
        table_friction=(1.0, 5e-3, 1e-4),
        table_offset=TABLE_OFFSET,
        handover_pos=HANDOVER_POS,
    ):
        super().__init__(
            table_full_size=table_full_size,
            table_friction=table_friction,
            table_offset=table_offset,
            has_legs=True,
            xml=str(ASSET_DIR / "arenas" / "hhrc_arena.xml"),
        )
        self.handover_pos = np.array(handover_pos, float)
        self.n_build_slots = int(n_build_slots)
        self.build_slot_positions = build_slot_positions(self.n_build_slots)
        self._mark_areas()
        self._aim_cameras()

    # table-body frame: origin at the table's center, top face at +half height
    def _on_table(self, xy, lift=0.0006):
        return np.array([xy[0] - self.center_pos[0], xy[1] - self.center_pos[1], self.table_half_size[2] + lift])

    def _mark_areas(self):
        body = self.table_body
        area = body.find("./geom[@name='robot_block_area']")
        area.set("pos", array_to_string(self._on_table(ROBOT_BLOCK_AREA_CENTER)))
        area.set("size", array_to_string([ROBOT_BLOCK_AREA_HALF[0], ROBOT_BLOCK_AREA_HALF[1], 0.0005]))
        marker = body.find("./geom[@name='handover_marker']")
        marker.set("pos", array_to_string(self._on_table(self.handover_pos[:2])))
        build = body.find("./geom[@name='build_area']")
        n_rows = max(1, int(np.ceil(self.n_build_slots / BUILD_SLOTS_PER_ROW)))
        n_cols = max(1, min(BUILD_SLOTS_PER_ROW, self.n_build_slots))
        half = (0.5 * n_rows * BUILD_SLOT_PITCH + 0.02, 0.5 * n_cols * BUILD_SLOT_PITCH + 0.02)
        build.set("pos", array_to_string(self._on_table(BUILD_AREA_CENTER)))
        build.set("size", array_to_string([half[0], half[1], 0.0005]))
        for i, p in enumerate(self.build_slot_positions):
            ET.SubElement(
                body,
                "geom",
                attrib={
                    "name": f"build_slot{i}",
                    "type": "box",
                    "size": array_to_string([BLOCK_HALF_SIZE + 0.004, BLOCK_HALF_SIZE + 0.004, 0.0005]),
                    "pos": array_to_string(self._on_table(p[:2], lift=0.0012)),
                    "rgba": "0.10 0.40 0.15 0.7",
                    "contype": "0",
                    "conaffinity": "0",
                    "group": "1",
                },
            )
            ET.SubElement(
                body,
                "site",
                attrib={
                    "name": f"build_slot{i}_site",
                    "pos": array_to_string(p - self.center_pos),
                    "size": "0.003",
                    "rgba": "0 0 0 0",
                },
            )

    def _aim_cameras(self):
        top = TABLE_TOP_Z
        views = {
            "hhrc_overview": ((1.25, -1.25, 1.95), (-0.05, 0.05, top)),
            "hhrc_handover": (
                tuple(self.handover_pos + np.array([0.42, -0.55, 0.34])),
                tuple(self.handover_pos + np.array([-0.03, 0.0, 0.0])),
            ),
        }
        for name, (pos, target) in views.items():
            cam = self.worldbody.find(f"./camera[@name='{name}']")
            cam.set("pos", array_to_string(pos))
            cam.set("xyaxes", array_to_string(look_at_xyaxes(pos, target)))
