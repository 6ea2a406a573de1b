"""How the agents are chosen and anchored on an uncertain cell: :class:`RobustSelection` and :class:`Anchoring`.

Both are groups of :class:`~hrc_core.training.settings.TrainingSettings` (``settings.selection``,
``settings.anchoring``) that a study varies and a person does not set. Neither has any effect on a cell without
uncertainty (variable times, failures or a disturbance of SPEC §3.3); whether they are in force on a run's cell
is decided in one place, :meth:`TrainingSettings.resolve`.

In files (saved agents, the run store, a study's ``[training]`` table) their fields keep the flat names they
had before they were grouped (``validation``, ``validation_every``, ``anchor``, ``anchor_bonus``, ...):
:data:`FILE_KEYS` maps each to its group and field, and errors name the file key.
"""
from __future__ import annotations

from dataclasses import dataclass


def _int_in(name: str, value, lo: int, hi: int) -> None:
    if not (isinstance(value, int) and not isinstance(value, bool) and lo <= value <= hi):
        raise ValueError(f"{name} must be an integer from {lo} to {hi}, got {value!r}")


def _number_in(name: str, value, lo: float, hi: float, hi_text: str) -> None:
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and lo <= value <= hi):
        raise ValueError(f"{name} must be a number from {lo:g} to {hi_text}, got {value!r}")


@dataclass(frozen=True)
class RobustSelection:
    """Robust selection (issue 13), used only when the run's cell is uncertain: which snapshot of the agents
    training returns, judged on greedy episodes of the run's uncertain cell rather than on one episode."""

    episodes: int = 100
    """File key ``validation``. Score each candidate snapshot of the agents (the untrained ones, episode 0,
    included) by their mean episode reward over this many greedy episodes on the run's *uncertain* cell, on
    validation seeds ``VALIDATION_SEED0 + k`` (apart from training's and the benchmarks' evaluation seeds), and
    return the best. 0 (off): the selection of before (:class:`KeepBest` on the nominal cell, or the last
    agents). Cells without uncertainty never use it. Default 100, off in ``thesis``; saved agents without the
    field load with 0 (``benchmarks/uncertain_training.py``, docs/training.md)."""
    every: int = 10
    """File key ``validation_every``. A snapshot is scored every this many episodes, and also, when the agents
    learn on the nominal cell, whenever that cell's greedy plan is one not seen before."""
    margin: float = 1.0
    """File key ``validation_margin``. A snapshot replaces the kept one only when its mean reward over the
    validation episodes beats the kept one's by more than this many standard errors of the paired per-seed
    differences (0: any gain), so that selection among many snapshots does not keep one that is better on the
    validation seeds by chance only. Default 1 with ``confirm`` (margin 2 without it; measured in
    ``benchmarks/uncertain_training.py``, docs/training.md)."""
    confirm: int = 1000
    """File key ``validation_confirm``. A snapshot that passes the validation episodes must also beat the kept
    one on this many confirmation episodes (seeds ``CONFIRM_SEED0 + k``, never used to pick a candidate) by
    more than ``confirm_margin`` paired standard errors before it replaces it: the validation seeds choose the
    candidate, fresh seeds judge it, so the winner's curse of choosing among many snapshots on one set of seeds
    does not reach the agents returned. Played only for a candidate that passes the validation episodes (and
    once for the kept snapshot, when the first such candidate comes). 0: off; saved agents without the field
    load with 0, as they were trained."""
    confirm_margin: float = 0.0
    """File key ``validation_confirm_margin``. With ``confirm``: the margin, in paired standard errors, on the
    confirmation episodes."""

    def __post_init__(self):
        _int_in("validation", self.episodes, 0, 100_000)
        _int_in("validation_every", self.every, 1, 100_000)
        _number_in("validation_margin", self.margin, 0, 100, "100")
        _int_in("validation_confirm", self.confirm, 0, 100_000)
        _number_in("validation_confirm_margin", self.confirm_margin, 0, 100, "100")


@dataclass(frozen=True)
class Anchoring:
    """Plan-anchored agents: the nominal optimum (:mod:`hrc_core.exact`), played as per-operator lists with
    repair as ``repair`` plays it (:class:`PlanAnchor`), adds ``bonus`` to the value of the action it would
    take now (its task, or waiting), so that the untrained agents play ``repair`` and what is learned decides
    where to deviate. The bonus is a bias of the policy, not part of what is learned."""

    enabled: bool = True
    """File key ``anchor``. :func:`train` solves the anchor itself only on an uncertain cell; the planning path
    (:func:`hrc_core.planning.best_plan`) gives it its exact plan on every cell of the crisp model,
    deterministic ones too, so that the agents start from that plan. The default (off in ``thesis``; saved
    agents without the field load with it off): measured in ``benchmarks/uncertain_training.py``
    (docs/training.md). Needs OR-Tools and one exact solve (up to ``ANCHOR_TIME_LIMIT`` seconds) when the
    agents are built for an uncertain cell."""
    bonus: float = 20.0
    """File key ``anchor_bonus``. What following the anchored plan is worth on top of an action's value."""
    plan_first: bool = False
    """File key ``anchor_plan_first``. With robust selection: score the untrained agents twice before training,
    with the plan played exactly (``PLAN_BONUS``, i.e. ``repair``) first and with ``bonus``, which is taken
    only when it beats the plan by the selection's margin; when it does not, the agents play the plan and
    training stops (nothing learned could overrule it). ``TrainedAgents.anchor_bonus`` is the bonus in use.
    Off by default: measured in ``benchmarks/uncertain_training.py`` (docs/training.md), it returned
    ``repair`` on both case studies and lost the reward that the bonus and learning gain there."""

    def __post_init__(self):
        _number_in("anchor_bonus", self.bonus, 0, 1e6, "1e6")


FILE_KEYS: dict[str, tuple[str, str]] = {
    "validation": ("selection", "episodes"),
    "validation_every": ("selection", "every"),
    "validation_margin": ("selection", "margin"),
    "validation_confirm": ("selection", "confirm"),
    "validation_confirm_margin": ("selection", "confirm_margin"),
    "anchor": ("anchoring", "enabled"),
    "anchor_bonus": ("anchoring", "bonus"),
    "anchor_plan_first": ("anchoring", "plan_first"),
}
"""A grouped field's flat name in files and studies -> ``(group, field)`` of :class:`TrainingSettings`."""
