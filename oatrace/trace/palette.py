"""One colour per recorded kind of thing, shared by the rerun view, the report and Foxglove.

Colours are ``#rrggbb`` strings (what matplotlib takes); `rgba255` gives the 0-255 tuple
rerun takes and `rgba01` the 0-1 floats of a Foxglove ``Color``. A reader who learns a
colour in one place (a set of an obstacle family is orange) reads it the same everywhere.

>>> rgba255(FAMILY_KIND_COLORS["scenario"], 0.5)
(31, 119, 180, 128)
>>> rgba01("#ff0000")
(1.0, 0.0, 0.0, 1.0)
"""

from __future__ import annotations

FAMILY_KIND_COLORS: dict[str, str] = {
    "scenario": "#1f77b4",  # matplotlib tab:blue
    "obstacle": "#ff8c00",  # darkorange
    "switch": "#2ca02c",  # tab:green
}
"""`SetFamily.kind` (one of `FAMILY_KINDS`, seed 000 section 4.3) -> its sets' colour."""

SET_COLOR = FAMILY_KIND_COLORS["scenario"]
"""Sets of a family whose kind is not recorded (the single family of the LTI controller)."""
UNUSED_SET_COLOR = "#8c8c8c"
"""Sets the run never claimed (the report's grey)."""
SCENARIO_COLORS: tuple[str, ...] = ("#d62728", "#9467bd", "#8c564b", "#bcbd22")
"""The obstacles of the i-th scenario of ``World.scenarios`` (tab:red, purple, brown, olive)."""
OBSTACLE_COLOR = SCENARIO_COLORS[0]
"""Polytopic obstacles of a single-scenario world."""
DISC_COLOR = "#008000"
"""Disc obstacles (seed 001: the circle of radius r)."""
SAFETY_COLOR = "#7fbf7f"
"""Safety circles of disc obstacles (radius delta_c)."""
ENVIRONMENT_COLOR = "#5a5a5a"
TRAJECTORY_COLOR = "#000000"
"""The path the robot travelled (the trail)."""
ROBOT_COLOR = "#ff7f0e"  # tab:orange
PREDICTION_COLOR = "#17becf"  # tab:cyan
START_COLOR = "#000000"
GOAL_COLOR = "#9400d3"
LANDMARK_COLOR = "#d62728"
FEATURE_COLORS: dict[str, str] = {
    "initial": "#2ca02c",  # tab:green
    "desired": "#1f77b4",  # tab:blue: S*, as in seed 001 Fig. 5 and the report
    "current": "#d62728",  # tab:red: S(k), ending at the final features
}
"""Image features of a visual servo: initial S(0), desired S*, current S(k)."""
SERIES_COLORS: tuple[str, ...] = (
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
)
"""Successive curves of one time-series panel (matplotlib's tab10)."""


def rgba255(color: str, alpha: float = 1.0) -> tuple[int, int, int, int]:
    """``#rrggbb`` and an opacity in [0, 1] as 0-255 (r, g, b, a)."""
    h = color.lstrip("#")
    if len(h) != 6:
        raise ValueError(f"not a #rrggbb colour: {color!r}")
    r, g, b = (int(h[i : i + 2], 16) for i in (0, 2, 4))
    return r, g, b, int(round(255 * min(max(alpha, 0.0), 1.0)))


def rgba01(color: str, alpha: float = 1.0) -> tuple[float, float, float, float]:
    """``#rrggbb`` and an opacity as 0-1 floats (r, g, b, a)."""
    r, g, b, _ = rgba255(color)
    return r / 255, g / 255, b / 255, float(min(max(alpha, 0.0), 1.0))


def family_color(kind: str | None) -> str:
    """The colour of a family of kind ``kind`` (`SET_COLOR` when unknown or None)."""
    return FAMILY_KIND_COLORS.get(kind or "", SET_COLOR)


__all__ = [
    "DISC_COLOR",
    "ENVIRONMENT_COLOR",
    "FAMILY_KIND_COLORS",
    "FEATURE_COLORS",
    "GOAL_COLOR",
    "LANDMARK_COLOR",
    "OBSTACLE_COLOR",
    "PREDICTION_COLOR",
    "ROBOT_COLOR",
    "SAFETY_COLOR",
    "SCENARIO_COLORS",
    "SERIES_COLORS",
    "SET_COLOR",
    "START_COLOR",
    "TRAJECTORY_COLOR",
    "UNUSED_SET_COLOR",
    "family_color",
    "rgba01",
    "rgba255",
]
