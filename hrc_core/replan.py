"""The nominal optimum of a cell: the one place a planner that plays a plan with repair gets it.

``repair``, ``rolling`` and ``lookahead`` (:mod:`hrc_core.policies`), the live dispatcher's repair
mode (:mod:`hrc_core.dispatch`) and the training anchor (:mod:`hrc_core.training.anchor`) all play
the exact model's plan for what a plan made beforehand can know (no variable times, failures or
disturbances, SPEC §3.2), solved with one worker within :data:`NOMINAL_SOLVE_SECONDS`. The planning
path's own solve (SPEC §5) is not this one: it has its own setting, ``--time-limit`` of ``plan`` and
``optimal`` (:data:`hrc_core.planning.EXACT_TIME_LIMIT`), and may use more workers.
"""
from __future__ import annotations

from .cell import Cell

__all__ = ["NOMINAL_SOLVE_SECONDS", "nominal_cell", "nominal_optimum"]

NOMINAL_SOLVE_SECONDS = 20.0
"""Seconds the nominal optimum may take (one CP-SAT worker) wherever it is solved to be played with
repair. Products of up to 100 components are proven optimal well within it on this project's
benchmarks (``benchmarks/results/exact.txt``); past it the best plan found is played."""


def nominal_cell(cell: Cell) -> Cell:
    """The same product and weights without variable times, failures or disturbances (what a
    plan made beforehand, or a re-solve, can know)."""
    s = cell.settings
    if not s.uncertain:
        return cell
    return Cell(cell.product, s.nominal())


def nominal_optimum(cell: Cell, time_limit: float = NOMINAL_SOLVE_SECONDS, seed: int = 0):
    """The exact model's plan for ``cell``'s nominal settings: ``(result, lists)``, the solver's
    :class:`~hrc_core.exact.ExactResult` and its per-operator lists of component indices. Raises
    ValueError where the exact model does not take the settings (the fuzzy outcome model, a negative
    ``α_tool``)."""
    from .exact import optimal_lists, solve   # OR-Tools only where the exact model is used
    result = solve(nominal_cell(cell), time_limit=time_limit, workers=1, seed=seed)
    return result, optimal_lists(result)
