"""The CSV files written: risks per task, cumulative risk per body part, angles (spreadsheet-safe).
"""
from __future__ import annotations

import csv
import io
import math
from typing import Iterable, Sequence

from hrc_core.csvio import safe_cell

from .names import ANGLE_COLUMNS, PARTS
from .records import Assessment, TaskRow


def _csv_text(header: Sequence[str], rows: Iterable[Sequence[object]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([safe_cell(v) if isinstance(v, str) else _number_text(v) for v in row])
    return out.getvalue()


def _number_text(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
            return str(int(value))
        return f"{value:.6g}"
    return str(value)


RISK_COLUMNS: tuple[str, ...] = ("task",) + tuple(
    f"{part}_{field}" for part in PARTS for field in ("cell", "posture", "risk")) + ("ergonomic_risk",)


def risks_csv(result: Assessment) -> str:
    """One row per task: per part the table cell, posture risk and risk
    after load, then the task's level (column ``ergonomic_risk``)."""
    rows = []
    for t in result.tasks:
        row: list[object] = [t.task]
        for part in PARTS:
            pr = t.parts[part]
            row += [f"{pr.cell[0]} & {pr.cell[1]}", pr.posture, pr.risk]
        rows.append(row + [t.level])
    return _csv_text(RISK_COLUMNS, rows)


CUMULATIVE_COLUMNS: tuple[str, ...] = (
    "part", "high_share", "medium_share", "low_share", "idle_share", "rule", "level", "colour")


def cumulative_csv(result: Assessment) -> str:
    """One row per body part: time shares of the cycle, rule, level."""
    rows = [[part, round(c.high, 4), round(c.medium, 4), round(c.low, 4), round(c.idle, 4),
             c.rule, c.level, c.colour] for part, c in result.cumulative.items()]
    return _csv_text(CUMULATIVE_COLUMNS, rows)


def angles_csv(rows: Sequence[TaskRow]) -> str:
    """Rows in the angles CSV format that :func:`read_angles_csv` reads."""
    out = []
    for r in rows:
        cells: list[object] = [r.task, round(r.duration, 6)]
        for part in PARTS:
            p = r.parts[part]
            cells += [round(p.x, 4), round(p.y, 4), round(p.load, 4)]
        out.append(cells)
    return _csv_text(ANGLE_COLUMNS, out)
