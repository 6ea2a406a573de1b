"""Plans through the simulator: the greedy baseline, a schedule replayed, per-operator orders
played strictly or with repair, and a plan's value, sequence and starts in time steps."""
from __future__ import annotations

import math

from ..base_policies import FixedListPolicy, GreedyPolicy
from ..cell import COBOT, HUMAN, Attempt, Cell, CellStuck
from .problem import _Problem


def _greedy_sequence(cell: Cell):
    ep = cell.run(GreedyPolicy())
    done = sorted((a for a in ep.attempts if a.completed), key=lambda a: (a.start, a.operator))
    return [(a.task, a.operator) for a in done], ep.total_reward


def _completing_greedy(cell: Cell) -> list[Attempt] | None:
    """The greedy policy starting only tasks its operator completes (else it waits): a plan of
    completed attempts when the greedy policy's own holds one that does not complete. None when
    the cell stalls that way (:class:`CellStuck`: this policy waits even where nobody else works,
    the rule of :func:`hrc_core.cell.waiting_stalls` not asked)."""
    greedy = GreedyPolicy()

    def policy(ep, op, cands):
        ok = [i for i in cands if cell.completes[op][i]]
        return greedy(ep, op, ok) if ok else None

    try:
        ep = cell.run(policy)
    except CellStuck:
        return None
    return ep.attempts if all(a.completed for a in ep.attempts) else None


def _replay(cell: Cell, seq, start: dict, dur) -> list[Attempt]:
    """The attempts of a schedule, through the simulator (``Episode.replay``: rewards and tool
    changes from Episode.resolve); raises AssertionError when a start breaks eligibility or the
    cobot's mode."""
    ep = cell.episode()

    def refused(i, t, reason):
        raise AssertionError(f"task {cell.task_id(i)} cannot start at {t}: {reason}")

    begun = ep.replay([(i, op, i, start[i], start[i] + dur[op][i], True, "done", "optimal") for i, op in seq],
                      on_refused=refused)
    if not ep.done:
        raise AssertionError("the schedule leaves components")
    return sorted(begun.values(), key=lambda a: (a.start, a.operator))


def _play_orders(cell: Cell, seq) -> list[Attempt] | None:
    """Each operator's tasks of ``seq`` in that order, through the simulator: a free operator
    starts its next task as soon as the cell lets it (eligible, open, the cobot in
    collaborative mode), else waits, even where nobody else works (the order is strict: the rule
    of :func:`hrc_core.cell.waiting_stalls` not asked). None when the cell stalls so."""
    lists = {op: [i for i, o in seq if o == op] for op in (HUMAN, COBOT)}
    pos = [0, 0]

    def policy(ep, op, cands):
        if pos[op] < len(lists[op]) and lists[op][pos[op]] in cands:
            pos[op] += 1
            return lists[op][pos[op] - 1], "optimal"
        return None

    ep = cell.episode()
    ep.offer(policy)
    while not ep.done:
        if ep.advance() is None:
            return None
        ep.offer(policy)
    if not all(a.completed for a in ep.attempts):
        return None
    return ep.attempts


def _play_repaired(cell: Cell, seq) -> list[Attempt] | None:
    """Each operator's tasks of ``seq`` played as ``repair`` plays lists (the first open task of its
    list, the other's where waiting would stall the cell: :func:`hrc_core.base_policies.list_choice`):
    a plan that obeys every rule even where the strict order of :func:`_play_orders` stalls on the
    cobot's mode rule. None unless every attempt completes."""
    ep = cell.run(FixedListPolicy({op: [i for i, o in seq if o == op] for op in (HUMAN, COBOT)}))
    if not all(a.completed for a in ep.attempts) or len(ep.attempts) != cell.n:
        return None
    return list(ep.attempts)


def _value(cell: Cell, attempts) -> float:
    """The episode reward of the run's objective (SPEC §2.6) of completed attempts."""
    return sum(a.reward for a in attempts) - cell.cycle_cost(max((a.end for a in attempts), default=0.0))


def _real_starts(P: _Problem, seq, start: dict[int, int]) -> dict[int, float]:
    """Starts in time steps as real times, each equal to the real (float) end of any attempt
    that ends at that step, so that a finish and a start at one instant stay in that order."""
    op_of = dict(seq)
    ends: dict[int, float] = {}
    out = {}
    for i in sorted(start, key=lambda i: start[i]):
        t = ends.get(start[i], start[i] / P.time_scale)
        out[i] = t
        e_step = start[i] + P.steps[op_of[i]][i]
        ends[e_step] = max(ends.get(e_step, -math.inf), t + P.duration[op_of[i]][i])
    return out


def _steps(P: _Problem, attempts) -> tuple[list, dict[int, int]]:
    """A plan's sequence and its starts in time steps."""
    seq = [(a.task, a.operator) for a in sorted(attempts, key=lambda a: (a.start, a.operator))]
    return seq, {a.task: round(a.start * P.time_scale) for a in attempts}
