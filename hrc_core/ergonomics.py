"""Ergonomic risk of a person's tasks: joint angles to risk (thesis chapter 6).

The method, step by step (details and decisions in ``docs/ergonomics.md``):

1. Posture (crisp, Tables 6.1 and 6.2): each body part's two angles give a
   table cell ``(x score, y score)``; the cell's traffic light is its posture
   risk Low/Medium/High.
2. Load (fuzzy, Table 6.3): a scikit-fuzzy system combines the posture risk
   with the load in %MVC. Its class reproduces Table 6.3 exactly; near the
   15 % and 40 % thresholds it also gives graded degrees of Low/Medium/High.
3. Over the cycle (fuzzy, the five rules of §6.4.1): the time shares of the
   cycle time spent at each after-load risk (weighted by the degrees) feed a
   second scikit-fuzzy system whose strongest rule gives each body part's
   cumulative risk Low/Minor/Medium/High.
4. Per task, the worst body part gives the product's ``ergonomic_risk``.

Angles come either from an angles CSV (:func:`read_angles_csv`) or from
keypoints seen by three cameras (:func:`read_keypoints_csv`,
:func:`angles_from_keypoints`, eq. 6.1).

Pure functions: no Streamlit, no files, no network. The only project imports are
:mod:`hrc_core.errors` and :mod:`hrc_core.csvio` (reading and writing CSV).
"""
from __future__ import annotations

import csv
import functools
import io
import math
import numbers
import threading
import warnings
from dataclasses import dataclass
from typing import Iterable, Literal, Mapping, Sequence

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from hrc_core.csvio import CsvError, read_table, safe_cell
from hrc_core.errors import InputError, Problem

# --------------------------------------------------------------------------
# Names and limits
# --------------------------------------------------------------------------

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

ANGLES_MAX_BYTES = 1_048_576      # 1 MiB: thousands of tasks fit
ANGLES_MAX_ROWS = 5_000           # tasks (a product has tens); 5,000 assess in ~3 s
KEYPOINTS_MAX_BYTES = 33_554_432  # 32 MiB: about 80,000 frames of 3-D points
KEYPOINTS_MAX_ROWS = 100_000      # frames: 55 min of video at 30 fps; read in ~8 s
MAX_TASK_NAME = 200               # characters
MAX_COLUMNS = 1_000               # columns of either file (a keypoints file has about 60)
_EPS = 1e-9


class ErgonomicsError(InputError):
    """Bad ergonomics input; ``problems`` lists every problem found."""


# --------------------------------------------------------------------------
# Data
# --------------------------------------------------------------------------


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


# --------------------------------------------------------------------------
# Crisp tables 6.1, 6.2, 6.3
# --------------------------------------------------------------------------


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


# --------------------------------------------------------------------------
# Fuzzy systems (built once, evaluated under a lock)
# --------------------------------------------------------------------------

#: Load memberships (%MVC), trapezoids; each pair crosses at 0.5 on a
#: Table 6.3 threshold (15, 40) and they add up to 1 everywhere.
LOAD_MEMBERSHIPS: dict[str, tuple[float, float, float, float]] = {
    "Low": (0, 0, 10, 20), "Medium": (10, 20, 35, 45), "High": (35, 45, 100, 100)}
#: Risk output memberships on [0, 1] (Low 0, Medium 0.5, High 1), triangles.
RISK_MEMBERSHIPS: dict[str, tuple[float, float, float]] = {
    "Low": (0, 0, 0.5), "Medium": (0, 0.5, 1), "High": (0.5, 1, 1)}
#: High-risk time share of the cycle: none (= 0), some (0 to 20 %), many (> 20 %).
HIGH_SHARE_MEMBERSHIPS: dict[str, tuple[float, float, float, float]] = {
    "none": (0, 0, 0, 0.02), "some": (0, 0.02, 0.15, 0.25), "many": (0.15, 0.25, 1, 1)}
#: Low/medium-risk time share: more or less than half of the cycle.
HALF_MEMBERSHIPS: dict[str, tuple[float, float, float, float]] = {
    "less": (0, 0, 0.3, 0.7), "more": (0.3, 0.7, 1, 1)}
#: Cumulative output on [0, 1]: Low 0, Minor 1/3, Medium 2/3, High 1.
CUMULATIVE_MEMBERSHIPS: dict[str, tuple[float, float, float]] = {
    "Low": (0, 0, 1 / 3), "Minor": (0, 1 / 3, 2 / 3),
    "Medium": (1 / 3, 2 / 3, 1), "High": (2 / 3, 1, 1)}
#: The five rules of §6.4.1: number -> consequent.
RULE_LEVELS: dict[int, CumulativeLevel] = {1: "Medium", 2: "Low", 3: "High", 4: "Minor", 5: "Medium"}


class _Simulation(ctrl.ControlSystemSimulation):
    """A simulation on arrays of ``size`` inputs that keeps the rule
    strengths and the output terms' accumulated degrees, which ``compute()``
    clears in array mode once it has defuzzified."""

    def __init__(self, system: ctrl.ControlSystem, size: int):
        super().__init__(system)
        self.size = size
        self.firing: list[np.ndarray] = []
        self.degrees: dict[str, np.ndarray] = {}

    def _array(self, value: object) -> np.ndarray:
        return np.broadcast_to(np.asarray(0.0 if value is None else value, dtype=float),
                               (self.size,)).copy()

    def defuzz_consequents(self):  # compute() calls this before clearing its state
        self.firing = [self._array(rule.aggregate_firing[self]) for rule in self.ctrl.rules]
        self.degrees = {label: self._array(term.membership_value[self])
                        for c in self.ctrl.consequents for label, term in c.terms.items()}
        return super().defuzz_consequents()


@dataclass(frozen=True)
class _Outcome:
    """Results of one array evaluation: per input, the centroid, the
    strength of each rule (rule order) and the degree of each output term."""

    scores: np.ndarray
    firing: list[np.ndarray]
    degrees: dict[str, np.ndarray]


#: One lock for every system: the library keeps a run's state on the shared
#: rules and terms, and silencing its warning changes process-wide filters.
_FUZZY_LOCK = threading.Lock()


class _FuzzySystem:
    """A scikit-fuzzy control system, evaluated on whole arrays of inputs
    (one ``compute()`` for all tasks and parts), safe across threads."""

    def __init__(self, rules: list[ctrl.Rule], output: ctrl.Consequent):
        self._system = ctrl.ControlSystem(rules)
        self._output = output.label

    def run(self, inputs: Mapping[str, Sequence[float]]) -> _Outcome:
        arrays = {name: np.asarray(values, dtype=float).reshape(-1) for name, values in inputs.items()}
        n = len(next(iter(arrays.values())))
        with _FUZZY_LOCK:
            sim = _Simulation(self._system, n)
            for name, values in arrays.items():
                sim.input[name] = values
            with warnings.catch_warnings():  # scikit-fuzzy 0.5 calls np.maximum in a deprecated way
                warnings.simplefilter("ignore", DeprecationWarning)
                sim.compute()
            scores = sim._array(sim.output.get(self._output))
            return _Outcome(scores, sim.firing, sim.degrees)


def _bounded_sum(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.fmin(1.0, a + b)


@functools.lru_cache(maxsize=1)
def _load_posture_system() -> _FuzzySystem:
    """Table 6.3 as nine Mamdani rules: posture (crisp 0/1/2) x load -> risk."""
    posture = ctrl.Antecedent(np.array([0.0, 1.0, 2.0]), "posture")
    for i, level in enumerate(LEVELS):   # 0, 1, 2 are exactly Low, Medium, High
        posture[level] = fuzz.trimf(posture.universe, [max(i - 1, 0), i, min(i + 1, 2)])
    load = ctrl.Antecedent(np.arange(0.0, 100.5, 0.5), "load")
    for level, abcd in LOAD_MEMBERSHIPS.items():
        load[level] = fuzz.trapmf(load.universe, list(abcd))
    risk = ctrl.Consequent(np.linspace(0.0, 1.0, 101), "risk")
    for level, abc in RISK_MEMBERSHIPS.items():
        risk[level] = fuzz.trimf(risk.universe, list(abc))
    # Two rules of one posture row may share a consequent (Low x Low and
    # Low x Medium -> Low): summing them keeps the degrees a partition.
    risk.accumulation_method = _bounded_sum
    rules = [ctrl.Rule(posture[p] & load[c], risk[TABLE_6_3[p][c]], label=f"{p} x {c}")
             for p in LEVELS for c in LEVELS]
    return _FuzzySystem(rules, risk)


@functools.lru_cache(maxsize=1)
def _cumulative_system() -> _FuzzySystem:
    """The five rules of §6.4.1 on the time shares of the cycle time."""
    universe = np.linspace(0.0, 1.0, 201)
    high = ctrl.Antecedent(universe, "high")
    for term, abcd in HIGH_SHARE_MEMBERSHIPS.items():
        high[term] = fuzz.trapmf(universe, list(abcd))
    medium = ctrl.Antecedent(universe, "medium")
    low = ctrl.Antecedent(universe, "low")
    for var in (medium, low):
        for term, abcd in HALF_MEMBERSHIPS.items():
            var[term] = fuzz.trapmf(universe, list(abcd))
    out = ctrl.Consequent(np.linspace(0.0, 1.0, 301), "cumulative")
    for level, abc in CUMULATIVE_MEMBERSHIPS.items():
        out[level] = fuzz.trimf(out.universe, list(abc))
    rules = [
        ctrl.Rule(high["none"] & medium["more"], out[RULE_LEVELS[1]], label="rule 1"),
        ctrl.Rule(high["none"] & low["more"], out[RULE_LEVELS[2]], label="rule 2"),
        ctrl.Rule(high["many"], out[RULE_LEVELS[3]], label="rule 3"),
        ctrl.Rule(high["some"] & low["more"], out[RULE_LEVELS[4]], label="rule 4"),
        ctrl.Rule(high["some"] & low["less"], out[RULE_LEVELS[5]], label="rule 5"),
    ]
    return _FuzzySystem(rules, out)


def after_load_many(postures: Sequence[Level], loads: Sequence[float]) -> list[AfterLoad]:
    """Table 6.3 by fuzzy inference for many (posture, load %MVC) pairs at once.

    The class is the consequent of largest degree, ties going to the lower
    class, so it equals :func:`crisp_after_load` for every load (15 % is
    still Low, as in the table). One scikit-fuzzy evaluation for all pairs.
    """
    if len(postures) != len(loads):
        raise ValueError("one load per posture")
    unknown = [p for p in postures if p not in LEVELS]
    if unknown:
        raise ValueError(f"posture must be one of {LEVELS}, not {unknown[0]!r}")
    if not postures:
        return []
    out = _load_posture_system().run(
        {"posture": [LEVELS.index(p) for p in postures], "load": loads})
    results = []
    for i in range(len(postures)):
        raw = [float(out.degrees[level][i]) for level in LEVELS]
        total = sum(raw) or 1.0
        degrees = {level: value / total for level, value in zip(LEVELS, raw)}
        level = LEVELS[_strongest_index([degrees[lv] for lv in LEVELS])]
        results.append(AfterLoad(level, degrees, float(out.scores[i])))
    return results


def after_load(posture: Level, load: float) -> AfterLoad:
    """Table 6.3 by fuzzy inference for one posture and load; for many, use
    :func:`after_load_many`, which costs one evaluation for all."""
    return after_load_many([posture], [float(load)])[0]


#: Rank of each rule's consequent: ties between rules go to the less severe.
_RULE_SEVERITY = {rule: CUMULATIVE_LEVELS.index(level) for rule, level in RULE_LEVELS.items()}


def cumulative_risks(shares: Sequence[tuple[float, float, float]]) -> list[CumulativeRisk]:
    """The five rules of §6.4.1 for many (high, medium, low) share triples.

    Shares are of the cycle time, each in [0, 1], adding up to at most 1;
    the rest of the cycle is idle and counts as low-risk time. The level is
    the consequent of the strongest rule; on a tie the less severe wins, so
    a share exactly on a threshold counts as not exceeding it.
    """
    checked = []
    for high, medium, low in shares:
        values = [float(v) for v in (high, medium, low)]
        if any(not math.isfinite(v) or v < -_EPS or v > 1 + _EPS for v in values):
            raise ValueError(f"shares must lie in [0, 1], not {values}")
        values = [min(max(v, 0.0), 1.0) for v in values]
        if sum(values) > 1 + 1e-6:
            raise ValueError(f"shares add up to more than 1: {values}")
        checked.append((*values, max(0.0, 1.0 - sum(values))))
    if not checked:
        return []
    out = _cumulative_system().run({
        "high": [c[0] for c in checked], "medium": [c[1] for c in checked],
        "low": [c[2] + c[3] for c in checked]})
    order = sorted(RULE_LEVELS, key=lambda r: (_RULE_SEVERITY[r], r))
    results = []
    for i, (high, medium, low, idle) in enumerate(checked):
        firing = tuple(float(f[i]) for f in out.firing)
        if max(firing) <= 0.0:  # cannot happen: the memberships cover [0, 1]
            results.append(CumulativeRisk(high, medium, low, idle, None, "Low", firing, 0.0))
            continue
        rule = order[_strongest_index([firing[r - 1] for r in order])]
        results.append(CumulativeRisk(high, medium, low, idle, rule, RULE_LEVELS[rule],
                                      firing, float(out.scores[i])))
    return results


def cumulative_risk(high: float, medium: float, low: float) -> CumulativeRisk:
    """The five rules of §6.4.1 for one body part; see :func:`cumulative_risks`."""
    return cumulative_risks([(high, medium, low)])[0]


def _strongest_index(values: Sequence[float]) -> int:
    """Index of the largest value; the first of near-equal ones."""
    top = max(values)
    return next(i for i, v in enumerate(values) if v >= top - _EPS)


# --------------------------------------------------------------------------
# Assessment
# --------------------------------------------------------------------------


def assess_part(part: str, x: float, y: float, load: float) -> PartRisk:
    """Posture (Table 6.1/6.2) and risk after load (Table 6.3) of one part."""
    cell = part_cell(part, x, y)
    posture = posture_level(part, cell)
    return PartRisk(part, x, y, load, cell, posture, load_class(load), after_load(posture, load))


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


# --------------------------------------------------------------------------
# Writing CSV (spreadsheet-safe)
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# Reading CSV
# --------------------------------------------------------------------------


def _table(data: bytes | str, max_bytes: int, max_rows: int, title: str
           ) -> tuple[list[str], list[tuple[int, dict[str, str]]], list[Problem]]:
    """Decode and split a CSV file: header, numbered records, row problems.

    Problems with the file as a whole raise at once; problems with a row's
    shape are returned with the others so that all are reported together.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    try:
        header, body = read_table(data, max_bytes=max_bytes, max_rows=max_rows, max_columns=MAX_COLUMNS,
                                  strict=True)
    except CsvError as exc:
        raise ErgonomicsError(exc.problems, title) from None
    records: list[tuple[int, dict[str, str]]] = []
    problems: list[Problem] = []
    for n, fields in enumerate(body, start=1):
        if len(fields) != len(header):
            problems.append(Problem(f"row {n}", "",
                                    f"{len(fields)} values, but the header has {len(header)} columns"))
            records.append((n, {}))
            continue
        records.append((n, {h: f.strip() for h, f in zip(header, fields)}))
    seen: set[str] = set()
    for name in header:
        if name in seen:
            problems.insert(0, Problem("", name, "the column appears more than once"))
        seen.add(name)
    if not records:
        problems.insert(0, Problem("", "", "the file has a header but no rows"))
    if len(header) == 1 and (";" in header[0] or "\t" in header[0]):
        problems.insert(0, Problem("", "", "not a comma-separated file: separate the columns with ','"))
    return header, records, problems


def _missing_columns(header: Sequence[str], required: Iterable[str]) -> list[Problem]:
    lower = {h.lower(): h for h in header}
    problems = []
    for name in required:
        if name not in header:
            hint = f" (found {lower[name]!r}: names are lower case)" if name in lower else ""
            problems.append(Problem("", name, f"the column is missing{hint}"))
    return problems


def _number(value: object, *, percent: bool = False) -> tuple[float | None, str | None]:
    """A finite number from a cell, or (None, reason)."""
    if isinstance(value, bool):
        return None, f"not a number: {value!r}"
    if isinstance(value, numbers.Real):
        number = float(value)
    else:
        text = "" if value is None else str(value).strip()
        if percent and text.endswith("%"):
            text = text[:-1].strip()
        if not text:
            return None, "empty: a number is needed"
        try:
            number = float(text)
        except ValueError:
            return None, f"not a number: {text!r}"
    if not math.isfinite(number):
        return None, f"must be a finite number, not {value!r}"
    return number, None


def _task_name(value: object) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return str(value).strip()


def rows_from_records(records: Iterable[Mapping[str, object]],
                      columns: Sequence[str] | None = None) -> list[TaskRow]:
    """Validated task rows from dicts (e.g. ``DataFrame.to_dict("records")``).

    Values may be numbers or text. Raises :class:`ErgonomicsError` listing
    every problem. ``columns`` is the header; by default the first record's keys.
    """
    numbered = list(enumerate(records, start=1))
    if columns is None:
        columns = list(numbered[0][1].keys()) if numbered else []
    problems = _missing_columns(columns, ANGLE_COLUMNS) if numbered else [
        Problem("", "", "there are no tasks")]
    rows, row_problems = _angle_rows(numbered, set(columns))
    problems += row_problems
    if problems:
        raise ErgonomicsError(problems, "bad angles")
    return rows


def _angle_rows(records: Sequence[tuple[int, Mapping[str, object]]], present: set[str]
                ) -> tuple[list[TaskRow], list[Problem]]:
    rows: list[TaskRow] = []
    problems: list[Problem] = []
    first_row: dict[str, int] = {}
    for n, rec in records:
        if not rec:
            continue  # a row of the wrong shape, already reported
        name = _task_name(rec.get("task")) if "task" in present else ""
        ident = name if name and "task" in present else f"row {n}"
        bad = False
        if "task" in present:
            if not name:
                problems.append(Problem(ident, "task", "empty: every task needs a name"))
                bad = True
            elif len(name) > MAX_TASK_NAME:
                problems.append(Problem(f"row {n}", "task", f"longer than {MAX_TASK_NAME} characters"))
                bad = True
            elif name in first_row:
                problems.append(Problem(ident, "task",
                                        f"duplicate task name (first at row {first_row[name]})"))
                bad = True
            else:
                first_row[name] = n
        values, number_problems = _read_numbers(rec, ANGLE_COLUMNS[1:], present, ident,
                                                ranged=ANGLE_COLUMNS)
        problems += number_problems
        bad = bad or len(values) < len(ANGLE_COLUMNS) - 1
        if not bad:
            parts = {p: PartInput(values[f"{p}_x"], values[f"{p}_y"], values[f"{p}_load"])
                     for p in PARTS}
            rows.append(TaskRow(name, values["duration"], parts))
    return rows, problems


def _read_numbers(rec: Mapping[str, object], columns: Iterable[str], present: set[str],
                  ident: str, ranged: Iterable[str]) -> tuple[dict[str, float], list[Problem]]:
    """The numbers of ``columns`` present in a record, and their problems;
    columns in ``ranged`` are also checked against their range."""
    ranged = set(ranged)
    values: dict[str, float] = {}
    problems: list[Problem] = []
    for column in columns:
        if column not in present:
            continue  # reported once as a missing column
        number, why = _number(rec.get(column), percent=column.endswith("_load"))
        if why is None and column in ranged:
            why = _range_problem(column, number)
        if why is not None:
            problems.append(Problem(ident, column, why))
        else:
            values[column] = number
    return values, problems


def _range_problem(column: str, value: float) -> str | None:
    if column == "duration" and value < 0:
        return f"a duration cannot be negative ({value:g} s)"
    if column.endswith("_load") and not 0 <= value <= 100:
        return f"a load is a percentage of MVC between 0 and 100, not {value:g}"
    if column.endswith(("_x", "_y")) and not -180 <= value <= 180:
        return f"an angle must be between -180 and 180 degrees, not {value:g}"
    return None


def read_angles_csv(data: bytes) -> list[TaskRow]:
    """Read and validate an angles CSV (columns :data:`ANGLE_COLUMNS`).

    One row per task: ``task`` (unique name), ``duration`` (s, >= 0), and per
    body part ``<part>_x``, ``<part>_y`` (degrees, -180..180) and
    ``<part>_load`` (%MVC, 0..100; a trailing % is allowed). Extra columns
    are ignored. At most :data:`ANGLES_MAX_BYTES` bytes and
    :data:`ANGLES_MAX_ROWS` rows. Raises :class:`ErgonomicsError` listing
    every problem, each naming the task (or "row N") and the column.
    """
    header, records, problems = _table(data, ANGLES_MAX_BYTES, ANGLES_MAX_ROWS, "bad angles file")
    problems += _missing_columns(header, ANGLE_COLUMNS)
    rows, row_problems = _angle_rows(records, set(header))
    problems += row_problems
    if problems:
        raise ErgonomicsError(problems, "bad angles file")
    return rows


# --------------------------------------------------------------------------
# Keypoints to angles (eq. 6.1)
# --------------------------------------------------------------------------

VIEWS: tuple[str, ...] = ("front", "left", "right")
JOINTS: tuple[str, ...] = ("shoulder", "elbow", "wrist", "hip")
#: (view, side, joint) points needed: both sides from the front, each side
#: from its own side camera.
KEYPOINTS: tuple[tuple[str, str, str], ...] = tuple(
    ("front", s, j) for s in SIDES for j in JOINTS) + tuple((s, s, j) for s in SIDES for j in JOINTS)
#: Columns of the keypoint CSV besides the coordinates (``frame`` optional).
KEYPOINT_FIELDS: tuple[str, ...] = ("task", "duration") + tuple(f"{p}_load" for p in PARTS)
#: The image-x direction the operator faces in each side camera (+1 right,
#: -1 left): cameras on the operator's left and right, looking at them, not
#: mirrored, see the operator face the image's left and right edges.
DEFAULT_FACING: dict[str, int] = {"left": -1, "right": 1}


def keypoint_column(view: str, side: str, joint: str, axis: str) -> str:
    """``<view>_<side>_<joint>_<axis>``, e.g. ``front_left_elbow_x``."""
    return f"{view}_{side}_{joint}_{axis}"


@dataclass(frozen=True)
class KeypointFrame:
    """One row of a keypoint CSV: a frame (or a task's one posture)."""

    row: int
    task: str
    frame: str
    duration: float
    loads: Mapping[str, float]
    points: Mapping[tuple[str, str, str], tuple[float, ...]]


def angle_between(v1: Sequence[float], v2: Sequence[float]) -> float:
    """Eq. 6.1: arccos(v1 . v2 / (|v1| |v2|)) in degrees, in [0, 180]."""
    a, b = np.asarray(v1, dtype=float), np.asarray(v2, dtype=float)
    na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
    if na == 0 or nb == 0:
        raise ValueError("the angle of a zero-length vector is undefined")
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / (na * nb), -1.0, 1.0))))


def _angles(v1: np.ndarray, v2: np.ndarray) -> np.ndarray:
    """Eq. 6.1 row by row on (n, d) arrays; NaN where a vector has length 0."""
    n1, n2 = np.linalg.norm(v1, axis=1), np.linalg.norm(v2, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.einsum("ij,ij->i", v1, v2) / (n1 * n2)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _signed(theta: np.ndarray, ref: np.ndarray, seg: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """theta, negative where ``seg`` turns away from ``ref`` against ``direction``."""
    with np.errstate(invalid="ignore", divide="ignore"):
        along = np.einsum("ij,ij->i", seg, ref) / np.einsum("ij,ij->i", ref, ref)
    perp = seg - along[:, None] * ref
    sign = np.where(np.einsum("ij,ij->i", perp, direction) < 0, -1.0, 1.0)
    return theta * sign


def frame_angles(points: Mapping[tuple[str, str, str], Sequence[float]],
                 facing: Mapping[str, int] = DEFAULT_FACING) -> dict[str, float]:
    """The eight angle columns (``<part>_x``, ``<part>_y``) of one frame.

    ``points`` maps each (view, side, joint) of :data:`KEYPOINTS` to its 2-D
    or 3-D coordinates. Raises ValueError where two keypoints coincide.
    """
    arrays = {key: np.asarray([points[key]], dtype=float) for key in KEYPOINTS}
    angles, undefined = _frame_angle_arrays(arrays, facing)
    bad = [column for column, mask in undefined.items() if mask[0]]
    if bad:
        raise ValueError(f"undefined angles (two keypoints coincide): {', '.join(bad)}")
    return {column: float(values[0]) for column, values in angles.items()}


def _frame_angle_arrays(p: Mapping[tuple[str, str, str], np.ndarray], facing: Mapping[str, int]
                        ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Angles per frame, and per angle column a mask of undefined frames.

    shoulder x: eq. 6.1 on (shoulder->elbow, shoulder->hip) in the side's
    own camera, negative when the elbow is behind the trunk line;
    shoulder y: the same in the front camera, negative towards the body's
    centre; elbow x: (shoulder->elbow, elbow->wrist) in the side camera;
    elbow y: the same in the front camera, negative when the forearm turns
    towards the body's centre.
    """
    angles: dict[str, np.ndarray] = {}
    undefined: dict[str, np.ndarray] = {}
    for side in SIDES:
        other = "right" if side == "left" else "left"
        for view, axis in ((side, "x"), ("front", "y")):
            sh, el, wr, hip = (p[(view, side, j)] for j in JOINTS)
            upper, trunk, fore = el - sh, hip - sh, wr - el
            if view == "front":
                direction = sh - p[("front", other, "shoulder")]
            else:
                direction = np.zeros_like(sh)
                direction[:, 0] = facing[side]
            zero = np.linalg.norm(direction, axis=1) == 0
            theta = _signed(_angles(upper, trunk), trunk, upper, direction)
            angles[f"{side}_shoulder_{axis}"] = theta
            undefined[f"{side}_shoulder_{axis}"] = np.isnan(theta) | zero
            theta = _angles(upper, fore)
            if view == "front":
                theta = _signed(theta, upper, fore, direction)
            angles[f"{side}_elbow_{axis}"] = theta
            undefined[f"{side}_elbow_{axis}"] = np.isnan(theta) | (zero if view == "front" else False)
    return angles, undefined


def read_keypoints_csv(data: bytes) -> list[KeypointFrame]:
    """Read and validate a keypoint CSV (see ``docs/ergonomics.md``).

    Columns: ``task``, optional ``frame``, ``duration`` (s) and the four
    ``<part>_load`` (%MVC) — equal on all rows of a task — and the
    coordinates ``<view>_<side>_<joint>_x``/``_y`` and optionally ``_z``
    (all or none) of :data:`KEYPOINTS`. One row per task or per frame.
    At most :data:`KEYPOINTS_MAX_BYTES` bytes and :data:`KEYPOINTS_MAX_ROWS`
    rows. Problems name "row N" (counted after the header) and the column.
    """
    title = "bad keypoints file"
    header, records, problems = _table(data, KEYPOINTS_MAX_BYTES, KEYPOINTS_MAX_ROWS, title)
    has_z = any(h.endswith("_z") and h[:-2] + "_x" in header for h in header)
    axes = ("x", "y", "z") if has_z else ("x", "y")
    coords = tuple(keypoint_column(*key, a) for key in KEYPOINTS for a in axes)
    problems += _missing_columns(header, KEYPOINT_FIELDS + coords)
    present = set(header)
    frames: list[KeypointFrame] = []
    firsts: dict[str, KeypointFrame] = {}
    seen: dict[tuple[str, str], int] = {}
    for n, rec in records:
        if not rec:
            continue  # a row of the wrong shape, already reported
        ident = f"row {n}"
        task = _task_name(rec.get("task"))
        frame = _task_name(rec.get("frame")) if "frame" in present else ""
        row_problems = []
        if "task" in present and not task:
            row_problems.append(Problem(ident, "task", "empty: every row needs its task's name"))
        elif len(task) > MAX_TASK_NAME:
            row_problems.append(Problem(ident, "task", f"longer than {MAX_TASK_NAME} characters"))
        if frame and task and (task, frame) in seen:
            row_problems.append(Problem(ident, "frame", f"task {task!r} has frame {frame!r} twice "
                                        f"(first at row {seen[(task, frame)]})"))
        seen.setdefault((task, frame), n)
        columns = KEYPOINT_FIELDS[1:] + coords
        values, number_problems = _read_numbers(rec, columns, present, ident, ranged=KEYPOINT_FIELDS)
        row_problems += number_problems
        if len(values) == len(columns) and not row_problems:
            kf = KeypointFrame(
                n, task, frame, values["duration"], {p: values[f"{p}_load"] for p in PARTS},
                {key: tuple(values[keypoint_column(*key, a)] for a in axes) for key in KEYPOINTS})
            row_problems += _same_as_first(kf, firsts.setdefault(task, kf))
            if not row_problems:
                frames.append(kf)
        problems += row_problems
    if problems:
        raise ErgonomicsError(problems, title)
    return frames


def _same_as_first(kf: KeypointFrame, first: KeypointFrame) -> list[Problem]:
    """Problems where a frame's duration or loads differ from its task's first row."""
    mine = {"duration": kf.duration} | {f"{p}_load": v for p, v in kf.loads.items()}
    theirs = {"duration": first.duration} | {f"{p}_load": v for p, v in first.loads.items()}
    return [Problem(f"row {kf.row}", column, f"{mine[column]:g} differs from {theirs[column]:g} "
                    f"on the first row of task {kf.task!r} (row {first.row})")
            for column in KEYPOINT_FIELDS[1:] if mine[column] != theirs[column]]


def angles_from_keypoints(frames: Sequence[KeypointFrame],
                          facing: Mapping[str, int] = DEFAULT_FACING,
                          aggregate: Literal["median", "mean"] = "median") -> list[TaskRow]:
    """Task rows (angles by eq. 6.1) from keypoint frames.

    Each frame gives eight angles; a task's angle is the median (or mean) of
    its frames'. Tasks keep the order of their first frame; duration and
    loads are the task's. Raises :class:`ErgonomicsError` naming the rows
    where an angle is undefined (two keypoints at the same place).
    """
    if aggregate not in ("median", "mean"):
        raise ValueError("aggregate must be 'median' or 'mean'")
    if set(facing) != set(SIDES) or any(facing[s] not in (-1, 1) for s in SIDES):
        raise ValueError("facing maps 'left' and 'right' to -1 or +1")
    if not frames:
        raise ErgonomicsError([Problem("", "", "there are no keypoint rows")], "bad keypoints")
    dims = {len(v) for f in frames for v in f.points.values()}
    if len(dims) != 1:
        raise ErgonomicsError([Problem("", "", "mixed 2-D and 3-D keypoints")], "bad keypoints")
    arrays = {key: np.asarray([f.points[key] for f in frames], dtype=float) for key in KEYPOINTS}
    angles, undefined = _frame_angle_arrays(arrays, facing)
    problems = [Problem(f"row {frames[i].row}", column,
                        f"undefined angle in task {frames[i].task!r}: two keypoints coincide")
                for column, mask in undefined.items() for i in np.flatnonzero(mask)]
    if problems:
        problems.sort(key=lambda p: int(p.id.split()[1]))
        raise ErgonomicsError(problems, "bad keypoints")
    by_task: dict[str, list[int]] = {}
    for i, f in enumerate(frames):
        by_task.setdefault(f.task, []).append(i)
    reduce = np.median if aggregate == "median" else np.mean
    rows = []
    for task, idx in by_task.items():
        first = frames[idx[0]]
        value = {column: float(reduce(a[idx])) for column, a in angles.items()}
        parts = {p: PartInput(value[f"{p}_x"], value[f"{p}_y"], first.loads[p]) for p in PARTS}
        rows.append(TaskRow(task, first.duration, parts))
    return rows
