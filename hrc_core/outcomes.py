"""What one attempt yields, per component and operator (SPEC §2.2; Tables 4.5, 7.4, 7.5).

Outcomes depend only on the component and the run's settings, so they are
worked out once per product and run into :class:`OperatorOutcomes` arrays;
the simulator then only looks them up.
"""
from __future__ import annotations

from dataclasses import dataclass

from .fuzzy import fuzzy_outcomes
from .product import HIGH, LOW, MEDIUM, Product, classify
from .rewards import COBOT_TOO_DIFFICULT_REWARD, NOT_COMPLETED_REWARD
from .settings import CellSettings

HUMAN, COBOT = 0, 1
OPERATORS = ("human", "cobot")

# (duration in table units, quality q, role term p) by skill, then difficulty class
HUMAN_TABLE = {
    "acceptable": {LOW: (2, 7, -10), MEDIUM: (3, 2, 10), HIGH: (3, 2, 10)},
    "medium": {LOW: (1, 10, -10), MEDIUM: (2, 7, 10), HIGH: (3, 2, 10)},
    "high": {LOW: (1, 10, -10), MEDIUM: (1, 10, 10), HIGH: (1, 10, 15)},
}
# by cobot feasibility class (Medium or High), then difficulty class (Low or Medium)
COBOT_TABLE = {
    HIGH: {LOW: (1, 10, 10), MEDIUM: (2, 7, 0)},
    MEDIUM: {LOW: (2, 7, 10), MEDIUM: (3, 2, 0)},
}
NOT_COMPLETED_UNITS = 3


@dataclass(frozen=True)
class OperatorOutcomes:
    """One operator's outcome of attempting each component (index = component)."""

    completed: tuple[bool, ...]
    """Whether an attempt completes (before any random cobot failure)."""
    units: tuple[float, ...]
    """Nominal duration in table time units."""
    quality: tuple[float, ...]
    """Recovered quality q of a completed attempt (0 otherwise)."""
    role: tuple[float, ...]
    """Role term p of a completed attempt (0 otherwise)."""
    fixed_reward: tuple[float, ...]
    """Reward of a not-completed attempt (0 for completed ones)."""


def outcome_tables(product: Product, settings: CellSettings) -> tuple[OperatorOutcomes, OperatorOutcomes]:
    """(human, cobot) outcomes for every component under ``settings``."""
    th = settings.thresholds
    diff = product.difficulties(settings.difficulty_weights)
    dcls = [classify(d, th.TD1, th.TD2) for d in diff]
    human_f = [c.human_feasibility for c in product.components]
    cobot_f = [c.cobot_feasibility for c in product.components]

    h_rows, c_rows = [], []
    for dc, hf, cf in zip(dcls, human_f, cobot_f):
        if classify(hf, th.TF1, th.TF2) == LOW:
            h_rows.append((False, NOT_COMPLETED_UNITS, 0, 0, NOT_COMPLETED_REWARD))
        else:
            dur, q, p = HUMAN_TABLE[settings.skill][dc]
            h_rows.append((True, dur, q, p, 0.0))
        fc = classify(cf, th.TF1, th.TF2)
        if fc == LOW:
            c_rows.append((False, NOT_COMPLETED_UNITS, 0, 0, NOT_COMPLETED_REWARD))
        elif dc == HIGH:
            c_rows.append((False, NOT_COMPLETED_UNITS, 0, 0, COBOT_TOO_DIFFICULT_REWARD))
        else:
            dur, q, p = COBOT_TABLE[fc][dc]
            c_rows.append((True, dur, q, p, 0.0))

    if settings.outcome_model == "fuzzy":
        td, tf = (th.TD1, th.TD2), (th.TF1, th.TF2)
        for rows, who, feas in ((h_rows, settings.skill, human_f), (c_rows, "cobot", cobot_f)):
            times, quals = fuzzy_outcomes(who, diff, feas, td, tf)
            for i, row in enumerate(rows):
                if row[0]:
                    rows[i] = (True, round(float(times[i]), 6), round(float(quals[i]), 6), row[3], 0.0)

    def pack(rows) -> OperatorOutcomes:
        cols = list(zip(*rows))
        return OperatorOutcomes(tuple(cols[0]), tuple(float(x) for x in cols[1]),
                                tuple(float(x) for x in cols[2]), tuple(float(x) for x in cols[3]),
                                tuple(float(x) for x in cols[4]))

    return pack(h_rows), pack(c_rows)
