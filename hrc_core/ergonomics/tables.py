"""The crisp tables of thesis chapter 6: posture cells (Tables 6.1, 6.2), risk after load (Table 6.3).
"""
from __future__ import annotations

from .names import LEVELS, Level


def shoulder_cell(x: float, y: float) -> tuple[int, int]:
    """Table 6.1: the (x score, y score) cell of the upper arm.

    x is flexion (+) / extension (-) seen from the side, y abduction (+) /
    inclination towards the body's centre (-) seen from the front.
    """
    if -20 <= x <= 20:          # the table's "-20 <= x < 0 or 0 < x <= 20", 0 included
        xs = 1
    elif x < -20 or x <= 45:
        xs = 2
    elif x <= 90:
        xs = 3
    else:
        xs = 4
    if y <= 0:
        ys = 0
    elif y <= 20:
        ys = 1
    elif y <= 45:
        ys = 2
    elif y <= 90:
        ys = 3
    else:
        ys = 4
    return xs, ys


def elbow_cell(x: float, y: float) -> tuple[int, int]:
    """Table 6.2: the (x score, y score) cell of the lower arm."""
    xs = 1 if 60 <= x <= 100 else 2
    ys = 0 if y == 0 else 1
    return xs, ys


def posture_level(part: str, cell: tuple[int, int]) -> Level:
    """The traffic light of a table cell (the thesis's colours are lost).

    The two scores add up, as in REBA/RULA. Upper arm: 1-2 Low, 3-4 Medium,
    5-8 High. Lower arm: 1 Low, 2 Medium, 3 High.
    """
    total = cell[0] + cell[1]
    if part.endswith("shoulder"):
        return "Low" if total <= 2 else "Medium" if total <= 4 else "High"
    if part.endswith("elbow"):
        return LEVELS[min(max(total, 1), 3) - 1]
    raise ValueError(f"unknown body part {part!r}")


def part_cell(part: str, x: float, y: float) -> tuple[int, int]:
    """Table 6.1 for a shoulder, Table 6.2 for an elbow."""
    return shoulder_cell(x, y) if part.endswith("shoulder") else elbow_cell(x, y)


def load_class(load: float) -> Level:
    """Table 6.3's columns: %MVC <= 15 Low, <= 40 Medium, above High."""
    return "Low" if load <= 15 else "Medium" if load <= 40 else "High"


#: Table 6.3: TABLE_6_3[posture][load class] (the table is symmetric).
TABLE_6_3: dict[str, dict[str, Level]] = {
    "Low": {"Low": "Low", "Medium": "Low", "High": "Medium"},
    "Medium": {"Low": "Low", "Medium": "Medium", "High": "High"},
    "High": {"Low": "Medium", "Medium": "High", "High": "High"},
}


def crisp_after_load(posture: Level, load: float) -> Level:
    """Table 6.3 read crisply."""
    return TABLE_6_3[posture][load_class(load)]
