"""The two fuzzy systems of thesis chapter 6: Table 6.3 (posture x load) and the rules of §6.4.1.

Each is built once and evaluated on whole arrays by
:class:`hrc_core.fuzzy_system.FuzzySystem` (one lock for all threads).
"""
from __future__ import annotations

import functools
import math
from typing import Sequence

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from hrc_core.fuzzy_system import FuzzySystem

from .names import _EPS, CUMULATIVE_LEVELS, LEVELS, CumulativeLevel, Level
from .records import AfterLoad, CumulativeRisk
from .tables import TABLE_6_3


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


def _bounded_sum(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.fmin(1.0, a + b)


@functools.lru_cache(maxsize=1)
def _load_posture_system() -> FuzzySystem:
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
    return FuzzySystem(rules)


@functools.lru_cache(maxsize=1)
def _cumulative_system() -> FuzzySystem:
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
    return FuzzySystem(rules)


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
    scores = out.outputs["risk"]
    results = []
    for i in range(len(postures)):
        raw = [float(out.degrees[level][i]) for level in LEVELS]
        total = sum(raw) or 1.0
        degrees = {level: value / total for level, value in zip(LEVELS, raw)}
        level = LEVELS[_strongest_index([degrees[lv] for lv in LEVELS])]
        results.append(AfterLoad(level, degrees, float(scores[i])))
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
    scores = out.outputs["cumulative"]
    order = sorted(RULE_LEVELS, key=lambda r: (_RULE_SEVERITY[r], r))
    results = []
    for i, (high, medium, low, idle) in enumerate(checked):
        firing = tuple(float(f[i]) for f in out.firing)
        if max(firing) <= 0.0:  # cannot happen: the memberships cover [0, 1]
            results.append(CumulativeRisk(high, medium, low, idle, None, "Low", firing, 0.0))
            continue
        rule = order[_strongest_index([firing[r - 1] for r in order])]
        results.append(CumulativeRisk(high, medium, low, idle, rule, RULE_LEVELS[rule],
                                      firing, float(scores[i])))
    return results


def cumulative_risk(high: float, medium: float, low: float) -> CumulativeRisk:
    """The five rules of §6.4.1 for one body part; see :func:`cumulative_risks`."""
    return cumulative_risks([(high, medium, low)])[0]


def _strongest_index(values: Sequence[float]) -> int:
    """Index of the largest value; the first of near-equal ones."""
    top = max(values)
    return next(i for i, v in enumerate(values) if v >= top - _EPS)
