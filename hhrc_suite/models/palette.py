"""The named block colors of the game (pure Python: no robosuite or mujoco import).

The task core imports only the names (``COLOR_NAMES``); the physics body uses the RGBA values.
"""

PALETTE: dict[str, tuple[float, float, float, float]] = {
    "red": (0.86, 0.12, 0.10, 1.0),
    "green": (0.10, 0.65, 0.20, 1.0),
    "blue": (0.10, 0.30, 0.90, 1.0),
    "yellow": (0.98, 0.85, 0.10, 1.0),
    "orange": (1.00, 0.50, 0.05, 1.0),
    "purple": (0.55, 0.20, 0.75, 1.0),
    "cyan": (0.10, 0.80, 0.85, 1.0),
    "white": (0.96, 0.96, 0.96, 1.0),
}

COLOR_NAMES: tuple[str, ...] = tuple(PALETTE)


def rgba(color: str) -> tuple[float, float, float, float]:
    """RGBA of a named color; a clear error for an unknown name."""
    try:
        return PALETTE[color]
    except KeyError:
        raise ValueError(f"unknown block color {color!r}; the palette has {', '.join(COLOR_NAMES)}") from None
