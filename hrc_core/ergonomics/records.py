"""The records the assessment reads (:class:`TaskRow`) and returns (:class:`Assessment`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from .names import CUMULATIVE_COLOURS, CumulativeLevel, Level


@dataclass(frozen=True)
class PartInput:
    """One body part in one task: angles in degrees and load in %MVC."""

    x: float
    y: float
    load: float


@dataclass(frozen=True)
class TaskRow:
    """One task as read: name, duration in seconds, the four body parts."""

    task: str
    duration: float
    parts: Mapping[str, PartInput]


@dataclass(frozen=True)
class AfterLoad:
    """Table 6.3 through the fuzzy system.

    ``level`` is the class (equal to the crisp Table 6.3), ``degrees`` the
    fuzzy degrees of Low/Medium/High (they add up to 1), ``score`` the
    centroid in [0, 1].
    """

    level: Level
    degrees: Mapping[str, float]
    score: float


@dataclass(frozen=True)
class PartRisk:
    """One body part in one task: table cell, posture risk, risk after load."""

    part: str
    x: float
    y: float
    load: float
    cell: tuple[int, int]
    posture: Level
    load_class: Level
    after_load: AfterLoad

    @property
    def risk(self) -> Level:
        """The risk after load (Table 6.3)."""
        return self.after_load.level


@dataclass(frozen=True)
class TaskRisk:
    """One task: its body parts and its one level (the worst part's)."""

    task: str
    duration: float
    share: float
    parts: Mapping[str, PartRisk]
    level: Level


@dataclass(frozen=True)
class CumulativeRisk:
    """One body part over the cycle (§6.4.1).

    Shares are of the cycle time: ``high``, ``medium``, ``low`` from the tasks
    (weighted by their fuzzy degrees), ``idle`` the time of the cycle in no
    task, which counts as low-risk time in the rules. ``rule`` is the number
    (1-5) of the strongest rule, ``firing`` the strengths of rules 1-5.
    """

    high: float
    medium: float
    low: float
    idle: float
    rule: int | None
    level: CumulativeLevel
    firing: tuple[float, ...]
    score: float

    @property
    def colour(self) -> str:
        """The thesis's traffic-light colour of ``level``."""
        return CUMULATIVE_COLOURS[self.level]


@dataclass(frozen=True)
class Assessment:
    """The result of :func:`assess`."""

    cycle_time: float
    tasks: tuple[TaskRisk, ...]
    cumulative: Mapping[str, CumulativeRisk]
