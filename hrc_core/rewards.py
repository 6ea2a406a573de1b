"""Rewards (eqs. 7.10, 7.11) and the mapping from pillar importances to α (SPEC §2.4, §2.5).

The mapping
-----------
The user gives economic, social and environmental importance, each 0–100.
Each pillar's α is

    α_pillar = BASE ** ((w_pillar − mean(w)) / SPAN),   BASE = 50, SPAN = 50

so equal importances give every α = 1 (the thesis default), and a pillar
rated 50 points above another gets an α 50 times larger: the ratio between
two pillars depends only on the difference of their importances. With the
other two at 50, social 0 → 100 moves α_H = α_E from 0.07 to 13.6 while the
others go from 3.7 to 0.27, a 180-fold swing of the social terms against the
rest; that is the range the thesis's trade-off study explored (α_social from
0.1 to 50, Fig. 7.10), and the range needed to move a hazardous task whose
other terms are worth ±10 to ±15 (SPEC §2.5). Economic drives α_t and α_tool,
social α_H and α_E, environmental α_q and α_e. α_p is not a pillar: always 1.

The cell's clock (SPEC §2.6)
----------------------------
Under objective ``cycle`` (the default) the episode also pays for the cell's
cycle: ``episode reward = Σ attempt rewards − α_c · makespan_u``, where
``makespan_u`` is the makespan on the scale of the ``t`` of eqs. 7.10/7.11
(table units, or seconds divided by the product's mean nominal time).
α_c is driven by the economic pillar with α_t's mapping (equal importances
give 1) unless the run sets it on its own (``CellSettings.cycle_weight``);
under objective ``thesis`` it is 0. :func:`cycle_cost` is the formula; the
cell, the plan's KPIs and the exact planner all call it.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

BASE = 50.0
SPAN = 50.0

NOT_COMPLETED_REWARD = -10.0
"""Low feasibility (Tables 7.4, 7.5) or a cobot failure (§7.5.5)."""
COBOT_TOO_DIFFICULT_REWARD = -20.0
"""The cobot on a High-difficulty task (Table 4.5)."""


@dataclass(frozen=True)
class Alphas:
    """The reward coefficients. Keys as in the plan file (SPEC §5)."""

    q: float = 1.0
    t: float = 1.0
    H: float = 1.0
    E: float = 1.0
    tool: float = 1.0
    e: float = 1.0
    p: float = 1.0
    c: float = 1.0
    """Cost of one unit of the cell's cycle time (SPEC §2.6); 0 under objective ``thesis``."""

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class PillarWeights:
    """Importance of the three sustainability pillars, each 0–100, not all 0."""

    economic: float = 50.0
    social: float = 50.0
    environmental: float = 50.0

    def __post_init__(self):
        for name, v in asdict(self).items():
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= 100):
                raise ValueError(f"{name} importance must be a number from 0 to 100, got {v!r}")
        if self.economic == self.social == self.environmental == 0:
            raise ValueError("the three importances cannot all be 0")

    def to_dict(self) -> dict:
        return {k: (int(v) if float(v).is_integer() else v) for k, v in asdict(self).items()}

    def shares(self) -> dict[str, float]:
        """Relative weight of each pillar (sums to 1), for the donut."""
        total = self.economic + self.social + self.environmental
        return {k: v / total for k, v in asdict(self).items()}


def alphas_from_weights(weights: PillarWeights) -> Alphas:
    """The documented mapping of the module docstring."""
    mean = (weights.economic + weights.social + weights.environmental) / 3.0

    def a(w: float) -> float:
        return BASE ** ((w - mean) / SPAN)

    econ, soc, env = a(weights.economic), a(weights.social), a(weights.environmental)
    return Alphas(q=env, t=econ, H=soc, E=soc, tool=econ, e=env, p=1.0, c=econ)


def human_reward(al: Alphas, quality: float, time: float, hazardous: float, ergonomic: float,
                 tool_change: bool, role: float) -> float:
    """Eq. 7.10 for a completed attempt of the person (Table 4.5 sign of the role term)."""
    return (al.q * quality - al.t * time - al.H * hazardous - al.E * ergonomic
            - al.tool * float(tool_change) + al.p * role)


def cobot_reward(al: Alphas, quality: float, time: float, role: float) -> float:
    """Eq. 7.11 for a completed attempt of the cobot (one energy unit per task)."""
    return al.q * quality - al.t * time - al.e * 1.0 + al.p * role


def cycle_cost(al: Alphas, makespan: float, time_unit: float = 1.0) -> float:
    """What the cell's cycle costs an episode (SPEC §2.6): ``α_c · makespan / time_unit``.

    ``time_unit`` is the product's mean nominal time when it gives durations
    in seconds (SPEC §2.3), else 1 (table units).
    """
    return al.c * makespan / time_unit
