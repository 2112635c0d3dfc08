"""Colored toy blocks (4.5 cm cubes) over ``assets/objects/block.xml``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from robosuite.models.objects import MujocoXMLObject
from robosuite.utils.mjcf_utils import array_to_string

from hhrc_suite.models.palette import rgba

ASSET_DIR = Path(__file__).resolve().parent / "assets"
BLOCK_HALF_SIZE = 0.0225  # m, half the edge of a block
UPRIGHT_TOL = np.deg2rad(10.0)  # a block is upright when one of its axes is within this of vertical


def block_is_upright(xmat, tol: float = UPRIGHT_TOL) -> bool:
    """True if one of the block's axes is within ``tol`` of world z (a cube has 6 resting faces)."""
    return float(np.max(np.abs(np.asarray(xmat).reshape(3, 3)[2, :]))) >= np.cos(tol)


class BlockObject(MujocoXMLObject):
    """A free cube of edge 4.5 cm in one of the palette's named colors.

    Args:
        name (str): unique object name (prefix of every element).
        color (str): a palette name (``hhrc_suite.models.palette.PALETTE``).
        density (float or None): overrides the XML density (600 kg/m^3, ~55 g a block).
    """

    def __init__(self, name: str, color: str = "red", density: float | None = None):
        self.color = color
        self.rgba = rgba(color)
        super().__init__(
            str(ASSET_DIR / "objects" / "block.xml"),
            name=name,
            joints=[dict(type="free", damping="0.0005")],
            obj_type="all",
            duplicate_collision_geoms=True,
        )
        for geom in self._obj.iter("geom"):
            if geom.get("group") == "1":
                geom.set("rgba", array_to_string(self.rgba))
            elif density is not None:
                geom.set("density", str(density))

    @property
    def half_size(self) -> float:
        return BLOCK_HALF_SIZE
