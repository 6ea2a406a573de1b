"""CP-SAT's parameters for each stage."""
from __future__ import annotations

from ortools.sat.python import cp_model


def _solver(time_limit: float, workers: int, seed: int, stage: int) -> cp_model.CpSolver:
    """CP-SAT with the portfolio each stage proves best with (docs/exact.md has the measurements):
    stage 1 the core-based search (its objective is a sum of Boolean terms), stage 2 the LP
    with the full linearisation."""
    solver = cp_model.CpSolver()
    prm = solver.parameters
    prm.max_time_in_seconds = max(0.001, float(time_limit))
    prm.num_workers = workers
    prm.random_seed = seed
    # CP-SAT would catch Ctrl+C (SIGINT) itself and only end its search early, so that a command or a
    # study told to stop went on with the next stage and the next row: the interrupt is Python's
    prm.catch_sigint_signal = False
    first = ["core", "max_lp"] if stage == 1 else ["max_lp", "default_lp"]
    if workers == 1:
        if stage == 1:
            prm.optimize_with_core = True
        else:
            prm.linearization_level = 2
    else:
        others = ["default_lp", "quick_restart", "reduced_costs", "pseudo_costs", "lb_tree_search",
                  "probing", "fixed", "core", "max_lp", "no_lp", "quick_restart_no_lp"]
        names = first + [o for o in others if o not in first]
        prm.subsolvers.extend(names[:workers])
    return solver
