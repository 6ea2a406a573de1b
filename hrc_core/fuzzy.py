"""The fuzzy systems, with scikit-fuzzy: the copilot (§7.5.3) and the fuzzy outcome model (§5.5.2).

Both take a task's difficulty and one operator's feasibility, which are fixed
per component, so each system is evaluated once for all components of a
product (scikit-fuzzy accepts arrays) and never per decision.

Memberships (a decision: the thesis's Figs. 5.11 and 7.6 are not in its text)
----------------------------------------------------------------------------
Inputs are split by three triangles over the product's own range
``[lo, hi]`` of that input: Low ``(lo, lo, m)``, Medium ``(lo, m, hi)``,
High ``(m, hi, hi)``, where ``m`` is the midpoint of the two class thresholds
(``(TD1 + TD2) / 2`` for difficulty, ``(TF1 + TF2) / 2`` for feasibility),
kept inside the range. The three always sum to 1, so every input fires at
least one rule. Outputs: effectiveness on [0, 1], time on [1, 3] table units,
quality on [2, 10], each with Low ``(a, a, mid)``, Medium ``(a, mid, b)``,
High ``(mid, b, b)``. Defuzzification: centroid (eq. 7.12).

Systems are cached (one per operator, ranges and thresholds) and shared by
every thread; :class:`hrc_core.fuzzy_system.FuzzySystem` evaluates them one
at a time.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from .fuzzy_system import FuzzySystem

TERMS = ("Low", "Medium", "High")

COBOT_COPILOT_RULES = (
    # (difficulty, cobot technical feasibility, effectiveness): Table 7.2, rules 1-9
    ("Low", "High", "High"), ("Low", "Medium", "Medium"), ("Low", "Low", "Low"),
    ("Medium", "High", "Medium"), ("Medium", "Medium", "Medium"), ("Medium", "Low", "Low"),
    ("High", "High", "Low"), ("High", "Medium", "Low"), ("High", "Low", "Low"),
)
HUMAN_COPILOT_RULES = (
    # (difficulty, human technical feasibility, effectiveness): Table 7.3, rules 1-9
    ("Low", "High", "Low"), ("Low", "Medium", "Medium"), ("Low", "Low", "Low"),
    ("Medium", "High", "Medium"), ("Medium", "Medium", "Medium"), ("Medium", "Low", "Low"),
    ("High", "High", "High"), ("High", "Medium", "High"), ("High", "Low", "Low"),
)

# Algorithm 5: (difficulty, feasibility) -> (time, quality). Only completed attempts
# use these: whether an attempt completes is decided by the crisp rules (SPEC §2.2).
# Rows marked "added" fill gaps of Algorithm 5 (see docs/model.md).
_ALL_LOW_FEAS = tuple(((d, "Low"), ("High", "Low")) for d in TERMS)  # added: "High penalty" rows
OUTCOME_RULES = {
    "acceptable": dict([
        (("Low", "High"), ("Medium", "Medium")), (("Low", "Medium"), ("Medium", "Medium")),
        (("Medium", "High"), ("High", "Low")), (("Medium", "Medium"), ("High", "Low")),
        (("High", "High"), ("High", "Low")), (("High", "Medium"), ("High", "Low")),
        *_ALL_LOW_FEAS]),
    "medium": dict([
        (("Low", "High"), ("Low", "High")), (("Low", "Medium"), ("Low", "High")),
        (("Medium", "High"), ("Low", "High")), (("Medium", "Medium"), ("Low", "High")),
        (("High", "High"), ("Medium", "Medium")),
        (("High", "Medium"), ("Medium", "Medium")),  # added: missing in Algorithm 5, as (High, High)
        *_ALL_LOW_FEAS]),
    "high": dict([
        *((((d, f), ("Low", "High")) for d in TERMS for f in ("Medium", "High"))),
        *_ALL_LOW_FEAS]),
    "cobot": dict([
        (("Low", "High"), ("Low", "High")), (("Low", "Medium"), ("Low", "High")),
        (("Medium", "High"), ("Medium", "Medium")),  # added: Table 7.4 (2, q 7)
        (("Medium", "Medium"), ("High", "Low")),     # added: Table 7.4 (3, q 2)
        (("High", "High"), ("High", "Low")), (("High", "Medium"), ("High", "Low")),  # added, never completed
        *_ALL_LOW_FEAS]),
}


def _input_terms(var: ctrl.Antecedent, lo: float, hi: float, t1: float, t2: float) -> None:
    m = min(max((t1 + t2) / 2.0, lo + 0.01 * (hi - lo)), hi - 0.01 * (hi - lo))
    u = var.universe
    var["Low"] = fuzz.trimf(u, [lo, lo, m])
    var["Medium"] = fuzz.trimf(u, [lo, m, hi])
    var["High"] = fuzz.trimf(u, [m, hi, hi])


def _output_terms(var: ctrl.Consequent, a: float, b: float, used=TERMS) -> None:
    """Low/Medium/High over [a, b]; only the terms some rule uses (scikit-fuzzy
    0.5 fails on array inputs when a consequent has a term no rule names)."""
    mid = (a + b) / 2.0
    u = var.universe
    shapes = {"Low": [a, a, mid], "Medium": [a, mid, b], "High": [mid, b, b]}
    for term in TERMS:
        if term in used:
            var[term] = fuzz.trimf(u, shapes[term])


def _span(values: np.ndarray) -> tuple[float, float]:
    lo, hi = float(np.min(values)), float(np.max(values))
    if hi - lo < 1e-9:
        lo, hi = lo - 1.0, hi + 1.0
    return lo, hi


@lru_cache(maxsize=64)
def _copilot_system(operator: str, d_range: tuple, f_range: tuple, td: tuple, tf: tuple):
    d = ctrl.Antecedent(np.linspace(*d_range, 201), "difficulty")
    f = ctrl.Antecedent(np.linspace(*f_range, 201), "feasibility")
    e = ctrl.Consequent(np.linspace(0.0, 1.0, 101), "effectiveness", defuzzify_method="centroid")
    _input_terms(d, *d_range, *td)
    _input_terms(f, *f_range, *tf)
    _output_terms(e, 0.0, 1.0)
    table = COBOT_COPILOT_RULES if operator == "cobot" else HUMAN_COPILOT_RULES
    rules = [ctrl.Rule(d[dt] & f[ft], e[et], label=f"{operator}-{k}") for k, (dt, ft, et) in enumerate(table, 1)]
    return FuzzySystem(rules)


def copilot_effectiveness(operator: str, difficulty, feasibility, td: tuple[float, float],
                          tf: tuple[float, float]) -> np.ndarray:
    """Effectiveness of each component for ``operator`` (``human`` or ``cobot``), Tables 7.2/7.3.

    ``difficulty`` and ``feasibility`` are arrays over the product's
    components; memberships span their ranges. One FIS evaluation for all.
    """
    dv, fv = np.asarray(difficulty, float), np.asarray(feasibility, float)
    return np.array(_copilot_values(operator, tuple(dv.tolist()), tuple(fv.tolist()), tuple(td), tuple(tf)))


@lru_cache(maxsize=256)
def _copilot_values(operator: str, dv: tuple, fv: tuple, td: tuple, tf: tuple) -> tuple:
    """The effectiveness values, remembered: a scikit-fuzzy evaluation costs milliseconds a component,
    and every live session of a product (a service with many cells, a session read back from the store)
    asks for the same ones. The values are exactly those computed (a tuple of the float64s)."""
    d, f = np.array(dv, float), np.array(fv, float)
    system = _copilot_system(operator, _span(d), _span(f), td, tf)
    return tuple(system.run({"difficulty": d, "feasibility": f}).outputs["effectiveness"].tolist())


@lru_cache(maxsize=64)
def _outcome_system(who: str, d_range: tuple, f_range: tuple, td: tuple, tf: tuple):
    d = ctrl.Antecedent(np.linspace(*d_range, 201), "difficulty")
    f = ctrl.Antecedent(np.linspace(*f_range, 201), "feasibility")
    time = ctrl.Consequent(np.linspace(1.0, 3.0, 101), "time", defuzzify_method="centroid")
    quality = ctrl.Consequent(np.linspace(2.0, 10.0, 101), "quality", defuzzify_method="centroid")
    _input_terms(d, *d_range, *td)
    _input_terms(f, *f_range, *tf)
    table = OUTCOME_RULES[who]
    _output_terms(time, 1.0, 3.0, {t for t, _ in table.values()})
    _output_terms(quality, 2.0, 10.0, {q for _, q in table.values()})
    rules = [ctrl.Rule(d[dt] & f[ft], (time[tt], quality[qt]), label=f"{who}-{dt}-{ft}")
             for (dt, ft), (tt, qt) in OUTCOME_RULES[who].items()]
    return FuzzySystem(rules)


def fuzzy_outcomes(who: str, difficulty, feasibility, td: tuple[float, float],
                   tf: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """(time in table units, quality) for each component, by Algorithm 5.

    ``who`` is a skill level (``acceptable``, ``medium``, ``high``) or ``cobot``.
    """
    dv, fv = np.asarray(difficulty, float), np.asarray(feasibility, float)
    times, quals = _outcome_values(who, tuple(dv.tolist()), tuple(fv.tolist()), tuple(td), tuple(tf))
    return np.array(times), np.array(quals)


@lru_cache(maxsize=256)
def _outcome_values(who: str, dv: tuple, fv: tuple, td: tuple, tf: tuple) -> tuple[tuple, tuple]:
    """The outcome values, remembered (as :func:`_copilot_values`)."""
    d, f = np.array(dv, float), np.array(fv, float)
    system = _outcome_system(who, _span(d), _span(f), td, tf)
    out = system.run({"difficulty": d, "feasibility": f}).outputs
    return tuple(np.asarray(out["time"], float).tolist()), tuple(np.asarray(out["quality"], float).tolist())
