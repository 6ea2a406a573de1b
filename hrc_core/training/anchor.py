"""The plan anchor (:class:`PlanAnchor`): the nominal optimum as ``repair`` plays it, a function of the episode."""
from __future__ import annotations

import time

from .. import replan
from ..base_policies import list_choice, repair_failure
from ..cell import Cell, Episode
from ..replan import NOMINAL_SOLVE_SECONDS

ANCHOR_TIME_LIMIT = NOMINAL_SOLVE_SECONDS
"""Seconds the exact planner has for the anchor's nominal optimum: :data:`hrc_core.replan.NOMINAL_SOLVE_SECONDS`,
as ``repair``'s."""


class PlanAnchor:
    """What ``repair`` (:class:`hrc_core.policies.FixedListPolicy`) would do now, without its state:
    ``lists`` are the nominal optimum's per-operator tasks in start order, and repair's own rules
    (:func:`hrc_core.policies.repair_failure`, :func:`hrc_core.policies.list_choice`) are applied to
    them. Tasks done or in progress are never open, so no list needs to be consumed: the choice is
    a function of the episode (the agents may deviate from it at any decision)."""

    def __init__(self, lists: dict[int, list[int]], seconds: float = 0.0):
        self.lists = {op: list(v) for op, v in lists.items()}
        self.seconds = seconds
        """Wall seconds of the exact solve that gave the lists (0 when loaded)."""

    @classmethod
    def solve(cls, cell: Cell, time_limit: float = ANCHOR_TIME_LIMIT) -> "PlanAnchor | None":
        """The anchor of ``cell``: its nominal optimum, as ``repair`` solves it (one worker, ``time_limit``
        seconds). None where the exact planner refuses the settings (e.g. a negative α_tool), and where
        it does not prove the optimum in time: the best plan found within a wall-clock limit depends
        on the machine's speed and load, and the agents' training would no longer be reproducible
        (measured at 100 components: two solves of one product gave anchored agents 24 reward apart)."""
        t0 = time.perf_counter()
        try:
            result, lists = replan.nominal_optimum(cell, time_limit)
        except ValueError:
            return None
        return cls(lists, time.perf_counter() - t0) if result.status == "OPTIMAL" else None

    def current_lists(self, ep: Episode) -> dict[int, list[int]]:
        """The lists as ``repair`` has them after the episode's attempts (none consumed)."""
        lists = {op: list(v) for op, v in self.lists.items()}
        for a in ep.attempts:
            repair_failure(lists, a, ep.cell.human_can)
        return lists

    def choice(self, ep: Episode, op: int, cands: list[int]) -> int | None:
        """The task ``repair`` would start for ``op`` now, or None (it would wait)."""
        pick = list_choice(self.current_lists(ep), ep, op, cands)
        return None if pick is None else pick[0]
