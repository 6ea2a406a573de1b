"""Built-in policies that drive the cell without learning (SPEC §6 ``simulate``).

A policy is a callable ``policy(episode, operator, candidates) -> (task, decided_by)``;
ties go to the candidate listed first (the product's row order). Those that need no solver
(random, greedy, fuzzy, a plan's lists with repair) are in :mod:`hrc_core.base_policies`, below
the exact planner; those that solve the exact model (``repair``, ``rolling``, ``lookahead``)
are here, above it: data flows one way, policies -> exact -> base_policies.
"""
from __future__ import annotations

import math
import time

from .base_policies import Copilot, FixedListPolicy, GreedyPolicy, RandomPolicy, list_choice, repair_failure
from . import replan
from .cell import COBOT, HUMAN, Cell, Episode, waiting_stalls
from .replan import NOMINAL_SOLVE_SECONDS, nominal_cell

__all__ = ["POLICIES", "ROLLING_TIME_LIMIT", "LOOKAHEAD_ALTERNATIVES", "make_policy", "nominal_cell",
           "repair_policy", "RollingPolicy", "LookaheadPolicy",
           # re-exported from base_policies
           "RandomPolicy", "GreedyPolicy", "Copilot", "repair_failure", "list_choice", "FixedListPolicy"]

POLICIES = ("random", "greedy", "fuzzy", "repair", "rolling", "lookahead")
ROLLING_TIME_LIMIT = 0.05
"""CP-SAT deterministic time (about seconds of one core) the ``rolling`` policy gives each re-solve
(docs/model.md, "Rolling re-optimisation")."""


def make_policy(name: str, cell: Cell, seed: int = 0):
    """A built-in policy by name: ``random``, ``greedy``, ``fuzzy``, ``repair`` or ``rolling``
    (the last two solve the exact model, SPEC §3.2: OR-Tools is imported then)."""
    if name == "random":
        return RandomPolicy(seed)
    if name == "greedy":
        return GreedyPolicy()
    if name == "fuzzy":
        return Copilot(cell)
    if name == "repair":
        return repair_policy(cell)
    if name == "rolling":
        return RollingPolicy(cell)
    if name == "lookahead":
        return LookaheadPolicy(cell)
    raise ValueError(f"unknown policy {name!r}; choose from {', '.join(POLICIES)}")


def repair_policy(cell: Cell, time_limit: float = NOMINAL_SOLVE_SECONDS) -> FixedListPolicy:
    """``repair`` (SPEC §3.2): the nominal optimum played as per-operator lists, with repair."""
    return FixedListPolicy(replan.nominal_optimum(cell, time_limit)[1])


def playout(nominal: Cell, ep: Episode, lists: dict[int, list[int]]) -> tuple[float, dict]:
    """Play ``lists`` (repair's rules) from ``ep``'s state to the end on the ``nominal`` cell: the
    episode reward and the forecast {(operator, task, start): (end, outcome)} of what is to come."""
    f = ep.fork(nominal)
    pol = FixedListPolicy(lists)
    pol._episode, pol._seen = f, len(f.attempts)
    n0 = len(f.attempts)
    f.offer(pol)
    while not f.done:
        if f.advance() is None:
            return -math.inf, {}
        f.offer(pol)
    return f.total_reward, {(a.operator, a.task, a.start): (a.end, a.outcome) for a in f.attempts[n0:]}


def resolve_job(planner, snap: Episode, lists: dict[int, list[int]]) -> dict[int, list[int]] | None:
    """One re-solve of ``rolling`` from the state ``snap`` warm-started from the forecast of ``lists``,
    as lists, or None (what a live dispatcher runs apart from its answers: a process of its own)."""
    hint = {}
    for (op, i, t) in playout(planner.cell, snap, lists)[1]:
        hint.setdefault(i, (op, t))
    sched = planner.schedule(snap, hint)
    return RollingPolicy.lists_of(sched) if sched else None


class RollingPolicy:
    """``rolling`` (SPEC §3.2): re-optimisation that never hands over less than its incumbent.

    The incumbent is the plan being played: repair's per-operator lists (:class:`FixedListPolicy`,
    from the nominal optimum, solved once for all episodes). Whenever the cell has left the
    incumbent's nominal forecast (a time, an outcome, a stop, the person's own choice, a component
    found harder), the exact model is re-solved from the cell's state within a fixed deterministic
    budget (``time_limit``, so the same state gives the same answer), warm-started from the
    incumbent's forecast; both plans are then played to the end on the nominal model from now
    (:meth:`Episode.fork`), and the re-solved one replaces the incumbent only when it scores more.
    Decisions are the incumbent's. ``decision_seconds`` holds every decision's wall time (the
    re-solve included: in a live cell it runs between events, :class:`hrc_core.dispatch.Dispatcher`);
    ``solves``, ``switches`` count the re-solves and the plans replaced."""

    name = "rolling"

    def __init__(self, cell: Cell, time_limit: float = ROLLING_TIME_LIMIT, workers: int = 1, seed: int = 0,
                 lists: dict[int, list[int]] | None = None, solve_seconds: float = NOMINAL_SOLVE_SECONDS,
                 live: bool = False):
        """``live``: never re-solve inside a decision; set ``wanted`` instead, for a live dispatcher
        to re-solve between events (:meth:`schedule_for`) and offer the result (:meth:`adopt`)."""
        from .exact import RollingPlanner   # OR-Tools only where the exact model is used
        self.nominal = nominal_cell(cell)
        if lists is None:
            lists = replan.nominal_optimum(self.nominal, solve_seconds, seed)[1]
        self.planned = {op: list(v) for op, v in lists.items()}
        self.planner = RollingPlanner(self.nominal, time_limit, workers, seed)
        self.decision_seconds: list[float] = []
        self.switches = 0
        self.live = live
        self.wanted = False
        """True when the cell has left the forecast and no re-solve has answered it yet (live)."""
        self._episode = None

    @property
    def solves(self) -> int:
        return self.planner.solves

    def _start_episode(self, ep: Episode) -> None:
        self._episode = ep
        self.incumbent = FixedListPolicy(self.planned)
        self._key = None
        self._forecast = self._playout(ep, self.planned)[1]
        self._checked = 0

    def _playout(self, ep: Episode, lists: dict[int, list[int]]) -> tuple[float, dict]:
        return playout(self.nominal, ep, lists)

    def _as_forecast(self, ep: Episode) -> bool:
        """Every attempt ended since the last check, and every one in progress, went as forecast."""
        fc = self._forecast
        for a in ep.attempts[self._checked:]:
            got = fc.get((a.operator, a.task, a.start))
            if got is None or abs(got[0] - a.end) > 1e-9 or got[1] != a.outcome:
                return False
        self._checked = len(ep.attempts)
        return all(fc.get((a.operator, a.task, a.start)) is not None for a in ep.current if a is not None)

    def _hint(self, ep: Episode) -> dict:
        """The incumbent's forecast from now as {task: (operator, start)} (the re-solve's warm start)."""
        hint = {}
        for (op, i, t) in self._playout(ep, self.lists_now(ep))[1]:
            hint.setdefault(i, (op, t))
        return hint

    def lists_now(self, ep: Episode) -> dict[int, list[int]]:
        """The incumbent's lists as they stand in ``ep`` (repair's rules applied to what happened)."""
        if ep is not self._episode:
            self._start_episode(ep)
        self.incumbent._update(ep)
        return {op: list(v) for op, v in self.incumbent.lists.items()}

    def schedule_for(self, ep: Episode) -> dict | None:
        """One re-solve from ``ep``'s state (a fork may be given: nothing of the policy changes but
        the solver's counters): {task: (operator, start)} or None."""
        return self.planner.schedule(ep, self._hint(ep))

    @staticmethod
    def lists_of(sched: dict) -> dict[int, list[int]]:
        return {op: [i for i, _ in sorted(((i, t) for i, (o, t) in sched.items() if o == op),
                                          key=lambda x: (x[1], x[0]))] for op in (HUMAN, COBOT)}

    def adopt(self, ep: Episode, cand: dict[int, list[int]] | None) -> bool:
        """Replace the incumbent with ``cand`` (lists) if it scores more played out from ``ep`` now on
        the nominal model (tasks no longer open dropped); True when it did. The forecast is renewed."""
        lists = self.lists_now(ep)
        value, forecast = self._playout(ep, lists)
        switched = False
        if cand:
            left = ((1 << ep.cell.n) - 1) & ~ep.removed & ~ep.busy
            cand = {op: [i for i in v if left >> i & 1] for op, v in cand.items()}
            missing = [i for i in range(ep.cell.n) if left >> i & 1 and i not in cand[HUMAN] and i not in cand[COBOT]]
            if not missing:
                c_value, c_forecast = self._playout(ep, cand)
                if c_value > value + 1e-9:
                    self.incumbent.lists, self.incumbent._given = cand, []
                    forecast, switched = c_forecast, True
                    self.switches += 1
        self._forecast = forecast
        self._checked = len(ep.attempts)
        self.wanted = False
        return switched

    def _improve(self, ep: Episode) -> None:
        sched = self.schedule_for(ep)
        self.adopt(ep, self.lists_of(sched) if sched else None)

    def __call__(self, ep: Episode, op: int, cands: list[int]):
        t0 = time.perf_counter()
        if ep is not self._episode:
            self._start_episode(ep)
        key = (ep.time, len(ep.attempts))
        if key != self._key:
            self._key = key
            if not self._as_forecast(ep):
                if self.live:
                    self.wanted = True
                else:
                    self._improve(ep)
        out = self.incumbent(ep, op, cands)
        self.decision_seconds.append(time.perf_counter() - t0)
        return out


LOOKAHEAD_ALTERNATIVES = 3
"""How many open tasks besides its own list's choice ``lookahead`` plays out at a decision."""


class LookaheadPolicy:
    """``lookahead``: repair with a one-step look-ahead (a rollout over repair's lists).

    At each decision of a free operator, repair's own choice (its list's next task, or waiting)
    and up to ``alternatives`` other open tasks (the next ones of its list, then of the other's)
    are each started now and the rest played with repair's lists to the end on the nominal model
    from now (:meth:`Episode.fork`); the best-scoring is taken, repair's choice on ties. On the
    nominal model from any state it therefore never ends below repair from that state.
    ``decision_seconds`` holds every decision's wall time."""

    name = "lookahead"

    def __init__(self, cell: Cell, alternatives: int = LOOKAHEAD_ALTERNATIVES,
                 lists: dict[int, list[int]] | None = None, solve_seconds: float = NOMINAL_SOLVE_SECONDS,
                 seed: int = 0):
        self.nominal = nominal_cell(cell)
        if lists is None:
            lists = replan.nominal_optimum(self.nominal, solve_seconds, seed)[1]
        self.lists = FixedListPolicy(lists)
        self.alternatives = alternatives
        self.decision_seconds: list[float] = []
        self.changed = 0

    def _score(self, ep: Episode, op: int, task: int | None, lists: dict[int, list[int]]) -> float:
        f = ep.fork(self.nominal)
        pol = FixedListPolicy(lists)
        pol._episode, pol._seen = f, len(f.attempts)
        if task is not None:
            f.start(op, task, "optimal")
        elif waiting_stalls(f, op):
            return -math.inf                     # nobody would be working
        f.offer(pol)
        while not f.done:
            if f.advance() is None:
                return -math.inf
            f.offer(pol)
        return f.total_reward

    def __call__(self, ep: Episode, op: int, cands: list[int]):
        t0 = time.perf_counter()
        base = self.lists
        base._update(ep)
        pick = list_choice(base.lists, ep, op, cands)
        own = None if pick is None else pick[0]
        order = [i for o in (op, 1 - op) for i in base.lists[o] if i in cands and i != own]
        options = [own] + order[:self.alternatives]
        best, best_score = own, None
        for task in options:
            lists = {o: [i for i in v if i != task] for o, v in base.lists.items()}
            if task is None:
                lists = {o: list(v) for o, v in base.lists.items()}
            score = self._score(ep, op, task, lists)
            if best_score is None or score > best_score + 1e-9:
                best, best_score = task, score
        self.decision_seconds.append(time.perf_counter() - t0)
        if best is None:
            return None
        for v in base.lists.values():
            if best in v:
                v.remove(best)
        base._given.append((op, best, op, len(ep.attempts)))
        self.changed += best != own
        return best, "optimal"
