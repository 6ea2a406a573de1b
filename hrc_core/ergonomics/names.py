"""Names of the body parts, the risk levels and the angles CSV's columns; the error of bad input.
"""
from __future__ import annotations

from typing import Literal

from hrc_core.errors import InputError

SIDES: tuple[str, ...] = ("left", "right")
PARTS: tuple[str, ...] = ("left_shoulder", "left_elbow", "right_shoulder", "right_elbow")
Level = Literal["Low", "Medium", "High"]
LEVELS: tuple[Level, ...] = ("Low", "Medium", "High")
#: The product's numeric form of a level (SPEC §1, thesis §5.5.1).
LEVEL_VALUES: dict[str, float] = {"Low": 0.0, "Medium": 0.5, "High": 1.0}
CumulativeLevel = Literal["Low", "Minor", "Medium", "High"]
CUMULATIVE_LEVELS: tuple[CumulativeLevel, ...] = ("Low", "Minor", "Medium", "High")
#: The thesis's traffic-light colours of the cumulative levels (§6.4.1).
CUMULATIVE_COLOURS: dict[str, str] = {
    "Low": "green", "Minor": "yellow", "Medium": "orange", "High": "red"}

#: Columns of the angles CSV, in order: task, duration, then x, y, load per part.
ANGLE_COLUMNS: tuple[str, ...] = ("task", "duration") + tuple(
    f"{part}_{field}" for part in PARTS for field in ("x", "y", "load"))

#: Tolerance of the comparisons of shares and strengths.
_EPS = 1e-9


class ErgonomicsError(InputError):
    """Bad ergonomics input; ``problems`` lists every problem found."""
