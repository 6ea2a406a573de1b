"""The assessment of a cycle's tasks: per task and body part, and per body part over the cycle.
"""
from __future__ import annotations

import math
import numbers
from typing import Iterable, Sequence

from hrc_core.errors import Problem

from .inference import after_load_many, cumulative_risks
from .names import LEVELS, PARTS, ErgonomicsError, Level
from .records import Assessment, PartRisk, TaskRisk, TaskRow
from .tables import load_class, part_cell, posture_level


def worst(levels: Iterable[str]) -> Level:
    """The most severe of some Low/Medium/High levels."""
    return LEVELS[max(LEVELS.index(level) for level in levels)]


def assess(rows: Sequence[TaskRow], cycle_time: float) -> Assessment:
    """Risk per task and body part, and per body part over the cycle.

    ``cycle_time`` in seconds must be positive and at least the sum of the
    tasks' durations. The time of the cycle in no task (idle) counts as
    low-risk time in the cumulative rules. A task's level is its worst body
    part's risk after load. Each fuzzy system is evaluated once, on arrays.
    """
    cycle = _check_cycle(rows, cycle_time)
    inputs = [(part, row.parts[part]) for row in rows for part in PARTS]
    cells = [part_cell(part, p.x, p.y) for part, p in inputs]
    postures = [posture_level(part, cell) for (part, _), cell in zip(inputs, cells)]
    after = after_load_many(postures, [p.load for _, p in inputs])
    risks = iter(PartRisk(part, p.x, p.y, p.load, cell, posture, load_class(p.load), a)
                 for (part, p), cell, posture, a in zip(inputs, cells, postures, after))
    tasks = []
    for row in rows:
        parts = {part: next(risks) for part in PARTS}
        tasks.append(TaskRisk(row.task, row.duration, row.duration / cycle, parts,
                              worst(pr.risk for pr in parts.values())))
    shares = [tuple(sum(t.share * t.parts[part].after_load.degrees[level] for t in tasks)
                    for level in ("High", "Medium", "Low")) for part in PARTS]
    cumulative = dict(zip(PARTS, cumulative_risks(shares)))
    return Assessment(cycle, tuple(tasks), cumulative)


def _check_cycle(rows: Sequence[TaskRow], cycle_time: float) -> float:
    problems = []
    if not rows:
        problems.append(Problem("", "", "there are no tasks"))
    ok = (isinstance(cycle_time, numbers.Real) and not isinstance(cycle_time, bool)
          and math.isfinite(cycle_time) and cycle_time > 0)
    if not ok:
        problems.append(Problem("", "cycle_time",
                                f"the cycle time must be a number of seconds > 0, not {cycle_time!r}"))
    elif rows:
        total = sum(r.duration for r in rows)
        if total > float(cycle_time) * (1 + 1e-9):
            problems.append(Problem("", "duration",
                                    f"the tasks take {total:g} s in all, more than the "
                                    f"cycle time of {float(cycle_time):g} s"))
    if problems:
        raise ErgonomicsError(problems, "bad ergonomics input")
    return float(cycle_time)


def task_levels(result: Assessment) -> dict[str, Level]:
    """{task: Low/Medium/High} for the product's ``ergonomic_risk`` column."""
    return {t.task: t.level for t in result.tasks}
