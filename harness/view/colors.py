"""One colour per robot, shared by plots, renders and logs (no plotting library needed)."""

from __future__ import annotations

__all__ = ["ROBOT_COLORS", "robot_color"]

ROBOT_COLORS: tuple[tuple[float, float, float], ...] = (
    (0.839, 0.153, 0.157),  # red
    (0.122, 0.467, 0.706),  # blue
    (0.173, 0.627, 0.173),  # green
    (1.000, 0.498, 0.055),  # orange
    (0.580, 0.404, 0.741),  # purple
    (0.549, 0.337, 0.294),  # brown
    (0.890, 0.467, 0.761),  # pink
    (0.498, 0.498, 0.498),  # grey
    (0.737, 0.741, 0.133),  # olive
    (0.090, 0.745, 0.812),  # cyan
)
"""One colour per robot (RGB in 0..1), shared by plots, renders and logs."""


def robot_color(index: int) -> tuple[float, float, float]:
    """The colour of robot ``index`` (0-based), cycling through :data:`ROBOT_COLORS`."""
    return ROBOT_COLORS[index % len(ROBOT_COLORS)]
