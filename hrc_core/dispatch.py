"""Live dispatch: the trained agents, the copilot alone, rolling re-optimisation or the repaired
optimal plan allocate tasks in a running cell (SPEC §7, §3.2).

A :class:`Dispatcher` keeps one :class:`~hrc_core.cell.Episode` of the one
simulator, but the outcomes come from the cell on the floor: ``report`` says
that an operator finished (``done``) or failed a task, at a measured time, and
the next assignments follow the cell's rules (eligibility, the cobot's modes,
a failed cobot task moving to the person) applied by ``cell.py`` itself.
Every assignment carries its reasons: the top three candidates with the
agent's Q-values and the copilot's effectiveness.

``mode="repair"`` plays the nominal optimum (:func:`hrc_core.exact.solve`, solved once at the
start with one worker and ``time_limit`` seconds) as per-operator lists with repair
(:class:`hrc_core.policies.FixedListPolicy`); when the solver proves nothing in time it plays
the best plan it found, and when it has none (settings the exact model does not take) the
copilot dispatches, said in :meth:`state` (``repair``). The rules are in docs/model.md,
"Repair dispatch".

The session is a list of events (start, reports, overrides); :meth:`to_dict`
stores it and :meth:`Dispatcher.resume` replays it, so a reload or a server
restart resumes where it was.
"""
from __future__ import annotations

import copy
import math
from time import perf_counter
from dataclasses import dataclass

from . import replan
from .cell import COBOT, HUMAN, OPERATORS, Cell, Episode, waiting_stalls
from .plan import Plan, make_plan
from .policies import Copilot
from .replan import NOMINAL_SOLVE_SECONDS
from .product import Product, bits
from .settings import CellSettings

OUTCOMES = ("done", "failed", "infeasible")
MODES = ("repair", "rolling")
"""Dispatcher modes beside the default (None: the agents if given, else the copilot)."""
REPAIR_TIME_LIMIT = NOMINAL_SOLVE_SECONDS
"""Seconds (wall, one worker) the repair mode gives the exact planner at the start of a session: the one
setting of every nominal optimum played with repair (:data:`hrc_core.replan.NOMINAL_SOLVE_SECONDS`)."""
WAIT = "(wait)"
"""The task name of a reason that says the agent chose to wait."""
DISPATCH_FORMAT = "hrc-dispatch/1"


class DispatchError(ValueError):
    """A report or override that cannot be taken; nothing was changed."""


MAX_SECONDS = 1e9
"""Latest time a report or an override may give, in seconds from the start (about 31 years)."""


def _seconds(time) -> float:
    """A reported time as a float, or :class:`DispatchError` (nothing has changed yet)."""
    if isinstance(time, bool):
        raise DispatchError(f"time must be a number of seconds, got {time!r}")
    try:
        t = float(time)
    except (TypeError, ValueError):
        raise DispatchError(f"time must be a number of seconds, got {str(time)[:40]!r}") from None
    if not math.isfinite(t):
        raise DispatchError(f"time must be a finite number of seconds, got {t!r}")
    if not 0 <= t <= MAX_SECONDS:
        raise DispatchError(f"time must be between 0 and {MAX_SECONDS:,.0f} seconds, got {t:g}")
    return t


@dataclass(frozen=True)
class Candidate:
    task: str
    q_value: float | None
    effectiveness: float | None


class Dispatcher:
    """Real-time allocation for one cell run. Ids are strings; operators ``human``/``cobot``."""

    def __init__(self, product: Product, agents=None, settings: CellSettings | None = None,
                 mode: str | None = None, time_limit: float = REPAIR_TIME_LIMIT, repair_plan: dict | None = None,
                 rolling_budget: float | None = None):
        """``mode``: None (the agents if given, else the copilot), ``rolling`` (re-solve the exact
        model at every event, SPEC §3.2) or ``repair`` (the nominal optimum, solved once here within
        ``time_limit`` seconds, played as lists with repair); with a mode the agents, if given, only
        supply the settings. ``repair_plan``: a repair mode's saved plan (``to_dict()["repair"]``),
        played instead of solving again (:meth:`resume` passes it). ``rolling``: the nominal optimum is
        solved here like repair's (or read from ``repair_plan``); its re-solves run in a thread between
        events, within ``rolling_budget`` (deterministic seconds; default the policy's), and a better
        plan found is taken at the next event (:meth:`_replan`), so a decision never waits for one."""
        if mode is not None and mode not in MODES:
            raise DispatchError(f"mode must be repair, rolling or None (the agents or the copilot), got "
                                f"{str(mode)[:40]!r}")
        if mode in ("repair", "rolling"):
            if isinstance(time_limit, bool) or not isinstance(time_limit, (int, float)) \
                    or not (math.isfinite(time_limit) and 0 < time_limit <= 600):
                raise DispatchError(f"time_limit must be a number of seconds above 0 and at most 600, got "
                                    f"{str(time_limit)[:40]!r}")
        if agents is not None:
            if agents.cell.product.sha256 != product.sha256:
                raise DispatchError("these agents were trained for another product")
            base = agents.cell.settings
        else:
            base = settings or CellSettings()
        # the plan for the floor is nominal: outcomes and times come from reports
        self.cell = Cell(product, base.nominal())
        self.product = product
        self.agents = agents
        self.copilot = Copilot(self.cell)
        self.mode = mode
        self.rolling = None
        self.repair: _Repair | None = None
        self.repair_plan: dict | None = None
        self.decision_seconds: list[float] = []
        """Wall time of every event's answer (the re-solves of ``rolling`` run apart)."""
        self._resolve = None         # rolling: (thread, result holder) of the re-solve under way
        self._replaying = False
        self._replay_plan = None
        if mode in ("repair", "rolling"):
            self.repair_plan = (_check_repair_plan(product, repair_plan) if repair_plan is not None
                                else _solve_repair_plan(self.cell, float(time_limit)))
            lists = self.repair_plan["lists"]
            if lists is not None:
                idx = {op: [product.index(t) for t in lists[name]] for op, name in ((HUMAN, "human"), (COBOT, "cobot"))}
                if mode == "repair":
                    self.repair = _Repair(self.cell, idx)
                else:
                    from .policies import ROLLING_TIME_LIMIT, RollingPolicy
                    self.rolling = RollingPolicy(self.cell, time_limit=rolling_budget or ROLLING_TIME_LIMIT,
                                                 lists=idx, live=True)
                    try:
                        _resolver().submit(int)      # the worker starts now, not inside the first answer
                    except Exception:  # noqa: BLE001 - no worker process: re-solves are tried again later
                        _reset_resolver()
        self.ep: Episode = self.cell.episode()
        self.events: list[dict] = []
        self.reasons: dict[str, list[Candidate]] = {"human": [], "cobot": []}
        self.started = False

    @property
    def method(self) -> str:
        """Who decides: ``repair``, ``rolling``, ``agents`` or ``copilot`` (a repair session without a
        plan is ``repair`` too: its copilot fallback is in ``state()["repair"]``)."""
        return self.mode or ("agents" if self.agents is not None else "copilot")

    # ---------------------------------------------------------------- deciding
    def _policy(self, ep: Episode, op: int, cands: list[int]):
        eff = self.copilot.effectiveness[op]
        if self.repair is not None:
            choice = self.repair(ep, op, cands)
            if choice is None and waiting_stalls(ep, op):
                self.repair.fallbacks += 1          # nobody would work: the copilot's choice keeps the cell going
                choice = self.copilot.choose(op, cands), "fuzzy"
            if choice is None:
                self.reasons[OPERATORS[op]] = []
                return None
            nxt = [i for i in self.repair.lists[op] if i != choice[0]][:2]
            self.reasons[OPERATORS[op]] = [Candidate(self.cell.task_id(i), None, float(eff[i]))
                                           for i in [choice[0], *nxt]]
            self.repair.holder[choice[0]] = op
            return choice
        if self.rolling is not None:
            choice = self.rolling(ep, op, cands)
            if choice is None and waiting_stalls(ep, op):
                choice = self.copilot.choose(op, cands), "fuzzy"     # nobody would work: keep the cell going
            self.reasons[OPERATORS[op]] = [] if choice is None else [
                Candidate(self.cell.task_id(choice[0]), None, float(eff[choice[0]]))]
            return choice
        if self.agents is not None:
            q = self.agents.q_values(ep, op, cands)
            ranked = sorted(cands, key=lambda i: (-q[i], i))
            reasons = [Candidate(self.cell.task_id(i), float(q[i]), float(eff[i])) for i in ranked[:3]]
            choice = self.agents.policy(ep, op, cands)
            if choice is None:       # the agent leaves the open tasks to the other operator for now
                reasons.insert(0, Candidate(WAIT, float(q[self.agents.encoder.wait]), None))
            self.reasons[OPERATORS[op]] = reasons
            return choice
        ranked = sorted(cands, key=lambda i: (-eff[i], i))
        self.reasons[OPERATORS[op]] = [Candidate(self.cell.task_id(i), None, float(eff[i])) for i in ranked[:3]]
        return ranked[0], "fuzzy"

    def _assign(self, replan: dict | None = None) -> dict:
        t0 = perf_counter()
        for op in (HUMAN, COBOT):
            if self.ep.current[op] is None:
                self.reasons[OPERATORS[op]] = []
        if self.repair is not None:
            self.repair.reconcile(self.ep)          # after every event, so a replay repairs the same way
        if self.rolling is not None:
            # the event applied to the lists here, at every event, live or replayed: never at a
            # moment that depends on when a re-solve finished (a replay must repair the same way)
            self.rolling.lists_now(self.ep)
            self._replan(replan)
        self.ep.offer(self._policy)
        if self.rolling is not None and self.rolling.wanted and not self._replaying and not self.ep.done:
            self._start_resolve()
        self.decision_seconds.append(perf_counter() - t0)
        return self.assignments()

    # ---------------------------------------------------------------- rolling between events
    def _start_resolve(self) -> None:
        """Re-solve from the cell as it is now, in a process of its own (:func:`_resolver`), so that
        no answer waits for the solver, not even for the interpreter's lock; one at a time (a newer
        state waits for the next event)."""
        if self._resolve is not None and not self._resolve.done():
            return
        from .policies import resolve_job
        rolling = self.rolling
        rolling.wanted = False
        try:
            self._resolve = _resolver().submit(resolve_job, rolling.planner, self.ep.fork(), _lists_seen(rolling, self.ep))
        except Exception:  # noqa: BLE001 - no worker process (a broken pool): the plan being played goes on
            _reset_resolver()
            self._resolve = None

    def wait_for_resolve(self, timeout: float | None = None) -> bool:
        """Wait for the re-solve under way, if any (tests, simulations); True when none is left running."""
        if self._resolve is None:
            return True
        from concurrent.futures import wait
        wait([self._resolve], timeout)
        return self._resolve.done()

    def _replan(self, replay: dict | None) -> None:
        """Before deciding: the plan a finished re-solve found replaces the one being played if it
        scores more from now (``rolling.adopt``); recorded on the event, so that a replay takes it
        at the same point without solving (``replay``: that record)."""
        if self._replaying:
            if replay is not None:
                idx = {op: [self.product.index(t) for t in replay[name]] for op, name in ((HUMAN, "human"), (COBOT, "cobot"))}
                self.rolling.lists_now(self.ep)
                self.rolling.incumbent.lists, self.rolling.incumbent._given = idx, []
                self.rolling.switches += 1
            return
        if self._resolve is None or not self._resolve.done():
            return
        future, self._resolve = self._resolve, None
        try:
            lists = future.result()
        except Exception:  # noqa: BLE001 - a failed re-solve leaves the plan being played
            lists = None
        self.rolling.planner.solves += 1
        if self.rolling.adopt(self.ep, lists) and self.events:
            lists = self.rolling.incumbent.lists
            self.events[-1]["replan"] = {OPERATORS[op]: [self.cell.task_id(i) for i in lists[op]] for op in (HUMAN, COBOT)}

    def assignments(self) -> dict:
        """{"human": id or None, "cobot": id or None}; None means waiting."""
        return {OPERATORS[op]: (self.cell.task_id(a.task) if (a := self.ep.current[op]) else None)
                for op in (HUMAN, COBOT)}

    # ---------------------------------------------------------------- the floor's side
    def start(self) -> dict:
        """The first assignment per operator."""
        if self.started:
            raise DispatchError("the run has already started")
        self.started = True
        self.events.append({"event": "start"})
        return self._assign(self._replay_plan)

    def report(self, operator: str, task, outcome: str, time: float | None = None) -> dict:
        """``operator`` finished ``task`` (``done``), could not this time (``failed``: the task stays
        open, a cobot's goes to the person) or cannot at all (``infeasible``, the cobot's only: closed
        to the cobot for the rest of the run, the person's from then on; refused when the person
        cannot complete it), at ``time`` seconds from the start (default: the nominal end).
        Returns the next assignments."""
        op, i = self._check(operator, task)
        if outcome not in OUTCOMES:
            raise DispatchError(f"outcome must be done, failed or infeasible, got {str(outcome)[:40]!r}")
        current = self.ep.current[op]
        if current is None or current.task != i:
            doing = self.cell.task_id(current.task) if current else "nothing"
            raise DispatchError(f"task {task} is not assigned to the {operator} (it is doing {doing})")
        end = current.end if time is None else _seconds(time)
        if not end >= current.start:
            raise DispatchError(f"time {time} is before the task started ({current.start:g})")
        if outcome == "infeasible" and (why := self._nobody_else(op, i)):
            raise DispatchError(f"task {task} cannot be closed to the {operator}: {why}, so nobody could finish "
                                "the run; report it failed to try again, or give it to the other operator")
        completed = outcome == "done"
        att = self.ep.resolve(op, i, completed, outcome, current.start, end, current.decided_by)
        self.ep.move_clock(max(self.ep.time, end))
        self.ep.finish(op, att)
        self.events.append({"event": "report", "operator": operator, "task": str(task), "outcome": outcome,
                            "time": end})
        return self._assign(self._replay_plan)

    def _nobody_else(self, op: int, i: int) -> str | None:
        """Why task ``i`` may not be closed to ``op`` (an ``infeasible`` report); None when it may.

        Only the cobot's: a task closed to the person would be the cobot's alone, and the cell
        closes a failed cobot task that the person can do by the table (SPEC §3.1), so one cobot
        failure would leave it to nobody. The cobot's is taken when the person can complete it."""
        bit = 1 << i
        if op == HUMAN:
            return ("a task closed to the person is the cobot's alone, and one cobot failure would then close it "
                    "to both")
        if self.ep.closed[HUMAN] & bit:
            return "it is closed to the person already"
        if not self.cell.completes[HUMAN][i]:
            return "the person cannot complete it either (product table)"
        return None

    def override(self, operator: str, task, time: float | None = None) -> dict:
        """A person chooses ``task`` for ``operator`` instead (recorded as ``decided_by: person``)."""
        op, i = self._check(operator, task)
        current = self.ep.current[op]
        now = self.ep.time if time is None else _seconds(time)
        if current is not None and current.task == i:
            raise DispatchError(f"task {task} is already the {operator}'s")
        if op == COBOT and self.ep.down:
            raise DispatchError("the cobot is stopped: restart it first")
        if i not in self.ep.open_tasks(op):
            raise DispatchError(f"task {task} is not open to the {operator} now")
        if now < self.ep.time:
            raise DispatchError(f"time {time} is before the last event ({self.ep.time:g})")
        displaced = self.ep.cancel(op)
        self.ep.move_clock(now)
        if self.repair is not None:
            self.repair.overridden(i, op, displaced.task if displaced is not None else None)
        start = current.start if current is not None and time is None else now
        units = self.cell.units[op][i] * self.cell.scale[op][i]
        completes = self.cell.completes[op][i]
        att = self.ep.resolve(op, i, completes, "done" if completes else "infeasible", start, start + units, "person")
        self.ep.begin(att)
        self.reasons[operator] = []
        self.events.append({"event": "override", "operator": operator, "task": str(task), "time": time})
        return self._assign(self._replay_plan)

    def stop(self, time: float | None = None) -> dict:
        """The cobot stops at ``time`` (default: now, the last event's time; SPEC §3.3): its task in
        progress, if any, is interrupted (its work lost, back to the pool) and it gets nothing until
        :meth:`restart`. Returns the next assignments (the person may be given the cobot's task)."""
        if not self.started:
            raise DispatchError("the run has not started: call start() first")
        if self.ep.down:
            raise DispatchError("the cobot is already stopped")
        now = self.ep.time if time is None else _seconds(time)
        if now < self.ep.time:
            raise DispatchError(f"time {time} is before the last event ({self.ep.time:g})")
        cur = self.ep.current[COBOT]
        if cur is not None and now < cur.start:
            raise DispatchError(f"time {time} is before the cobot's task started ({cur.start:g})")
        self.ep.stop_cobot(now)
        self.reasons["cobot"] = []
        self.events.append({"event": "stop", "time": now})
        return self._assign(self._replay_plan)

    def restart(self, time: float | None = None) -> dict:
        """The stopped cobot works again at ``time`` (default: now); returns the next assignments."""
        if not self.started:
            raise DispatchError("the run has not started: call start() first")
        if not self.ep.down:
            raise DispatchError("the cobot is not stopped")
        now = self.ep.time if time is None else _seconds(time)
        if now < self.ep.time:
            raise DispatchError(f"time {time} is before the last event ({self.ep.time:g})")
        self.ep.restart_cobot(now)
        self.events.append({"event": "restart", "time": now})
        return self._assign(self._replay_plan)

    @property
    def cobot_stopped(self) -> bool:
        return self.ep.down

    def _check(self, operator: str, task) -> tuple[int, int]:
        if not self.started:
            raise DispatchError("the run has not started: call start() first")
        if operator not in OPERATORS:
            raise DispatchError(f"operator must be human or cobot, got {operator!r}")
        try:
            i = self.product.index(str(task))
        except KeyError:
            raise DispatchError(f"unknown task {task!r}") from None
        if self.ep.removed & (1 << i):
            raise DispatchError(f"task {task} is already done")
        return OPERATORS.index(operator), i

    # ---------------------------------------------------------------- reading
    @property
    def finished(self) -> bool:
        return self.ep.done

    def state(self) -> dict:
        ids = self.cell.task_id
        in_progress = {OPERATORS[op]: (ids(a.task) if (a := self.ep.current[op]) else None) for op in (HUMAN, COBOT)}
        return {
            "done": [ids(i) for i in bits(self.ep.removed)],
            "in_progress": in_progress,
            "eligible": [ids(i) for i in bits(self.ep.elig.mask & ~self.ep.busy)],
            "log": [self._attempt_dict(a) for a in self.ep.attempts],
            "time": self.ep.time,
            "reasons": {k: [c.__dict__ for c in v] for k, v in self.reasons.items()},
            "finished": self.finished,
            "method": self.method,
            "cobot_stopped": self.ep.down,
            **({"repair": self._repair_state()} if self.mode == "repair" else {}),
        }

    def _repair_state(self) -> dict:
        """The repair mode's plan: how it was found (``status``: OPTIMAL, FEASIBLE or NONE for the
        copilot fallback), ``note`` in words, the tasks each list has left, and the counts of repairs
        (a task moved to another list) and of fallbacks (the copilot's choice where nobody would work)."""
        p, r = self.repair_plan, self.repair
        ids = self.cell.task_id
        return {"status": p["status"], "note": p["note"], "solve_seconds": p["solve_seconds"],
                "planned": _copy_lists(p["lists"]),
                "lists": None if r is None else {OPERATORS[op]: [ids(i) for i in r.lists[op]]
                                                 for op in (HUMAN, COBOT)},
                "repairs": 0 if r is None else r.repairs, "fallbacks": 0 if r is None else r.fallbacks}

    def _attempt_dict(self, a) -> dict:
        return {"task": self.cell.task_id(a.task), "operator": OPERATORS[a.operator], "start": a.start,
                "end": a.end, "completed": a.completed, "outcome": a.outcome, "quality": a.quality,
                "reward": a.reward, "tool_change": a.tool_change, "decided_by": a.decided_by}

    def to_plan(self) -> Plan:
        """The executed log as a plan (SPEC §5); its times were measured."""
        extra = {"policy": "live", "measured": True,
                 "dispatcher": self.mode or ("rl" if self.agents else "fuzzy")}
        if self.mode == "repair":
            extra["repair_plan"] = self.repair_plan["status"]
        plan = make_plan(self.cell, self.ep.attempts, extra)
        if self.ep.stops:
            plan.extra["stops"] = [[a, b if math.isfinite(b) else None] for a, b in self.ep.stops]
        return plan

    # ---------------------------------------------------------------- resuming
    def to_dict(self) -> dict:
        return {"format": DISPATCH_FORMAT, "product_sha256": self.product.sha256,
                "settings": self.cell.settings.to_dict(), "agents": self.agents is not None,
                "mode": self.mode, "events": list(self.events),
                **({"repair": {**self.repair_plan, "lists": _copy_lists(self.repair_plan["lists"])}}
                   if self.mode in ("repair", "rolling") else {})}

    @classmethod
    def resume(cls, product: Product, data: dict, agents=None) -> "Dispatcher":
        """Rebuild a session from :meth:`to_dict` by replaying its events."""
        if data.get("format") != DISPATCH_FORMAT:
            raise DispatchError("not a saved live-dispatch session")
        if data.get("product_sha256") != product.sha256:
            raise DispatchError("this session was for another product")
        if bool(data.get("agents")) != (agents is not None):
            raise DispatchError("this session was run " + ("with" if data.get("agents") else "without")
                                + " trained agents")
        d = cls(product, agents, None if agents else CellSettings.from_dict(data["settings"]), data.get("mode"),
                repair_plan=data.get("repair"))
        d._replaying = True
        for e in data["events"]:
            d._replay_plan = e.get("replan")
            if e["event"] == "start":
                d.start()
            elif e["event"] == "report":
                d.report(e["operator"], e["task"], e["outcome"], e["time"])
            elif e["event"] == "override":
                d.override(e["operator"], e["task"], e["time"])
            elif e["event"] == "stop":
                d.stop(e["time"])
            elif e["event"] == "restart":
                d.restart(e["time"])
            if e.get("replan") is not None:
                d.events[-1]["replan"] = e["replan"]
        d._replaying = False
        d._replay_plan = None
        return d


# ---------------------------------------------------------------- rolling's re-solves
_RESOLVER = None


def _resolver():
    """The one worker process of the live rolling re-solves (forkserver: no copy of the server's threads)."""
    global _RESOLVER
    if _RESOLVER is None:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        import atexit
        _RESOLVER = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("forkserver"))
        atexit.register(_reset_resolver, wait=True)      # before the interpreter's own teardown
    return _RESOLVER


def _reset_resolver(wait: bool = False) -> None:
    global _RESOLVER
    if _RESOLVER is not None:
        _RESOLVER.shutdown(wait=wait, cancel_futures=True)
    _RESOLVER = None


def _lists_seen(rolling, ep: Episode) -> dict[int, list[int]]:
    """The incumbent's lists as they stand in ``ep``, worked out on a copy: the incumbent itself is
    brought up to date only at the events (:meth:`Dispatcher._assign`), where a replay does it too."""
    probe = copy.copy(rolling.incumbent)
    probe.lists = {op: list(v) for op, v in rolling.incumbent.lists.items()}
    probe._given = list(rolling.incumbent._given)
    probe._update(ep)
    return probe.lists


# ---------------------------------------------------------------- repair mode
def _solve_repair_plan(cell: Cell, time_limit: float) -> dict:
    """The nominal optimum as per-operator lists of ids, or no lists (the copilot) when the exact
    model does not take these settings; what happened is in ``status`` and ``note``."""
    t0 = perf_counter()
    try:
        res, lists = replan.nominal_optimum(cell, time_limit)
    except (ValueError, AssertionError, ImportError) as exc:
        return {"status": "NONE", "lists": None, "solve_seconds": round(perf_counter() - t0, 3),
                "note": f"no plan: {exc}; the copilot dispatches instead"}
    secs = round(perf_counter() - t0, 3)
    note = (f"the optimal plan, proved in {secs:g} s" if res.status == "OPTIMAL" else
            f"the best plan found in the {time_limit:g} s limit, not proved optimal (gap at most "
            f"{100 * res.gap:.1f} %)")
    return {"status": res.status, "lists": {"human": [cell.task_id(i) for i in lists[HUMAN]],
                                            "cobot": [cell.task_id(i) for i in lists[COBOT]]},
            "solve_seconds": secs, "note": note}


def _copy_lists(lists: dict | None) -> dict | None:
    return None if lists is None else {k: list(v) for k, v in lists.items()}


def _check_repair_plan(product: Product, plan) -> dict:
    """A saved repair plan, checked against the product (DispatchError when it does not fit)."""
    if not isinstance(plan, dict) or plan.get("status") not in ("OPTIMAL", "FEASIBLE", "NONE"):
        raise DispatchError("the saved repair plan is not one this dispatcher wrote")
    lists = plan.get("lists")
    if lists is not None:
        if not isinstance(lists, dict) or set(lists) != {"human", "cobot"}:
            raise DispatchError("the saved repair plan has no human and cobot lists")
        seen = [str(t) for v in lists.values() for t in (v if isinstance(v, list) else [None])]
        if sorted(seen) != sorted(product.ids):
            raise DispatchError("the saved repair plan's lists are not this product's tasks, each once")
        lists = {k: [str(t) for t in v] for k, v in lists.items()}
    return {"status": plan["status"], "lists": lists, "solve_seconds": plan.get("solve_seconds"),
            "note": str(plan.get("note", ""))}


class _Repair:
    """The repair mode's plan played as lists (``policy``, a :class:`FixedListPolicy`; ``lists``:
    its per-operator task lists as they stand) and the repairs the live cell needs beside the
    simulated one's: after every event each open task in neither list (failed, reported infeasible,
    or displaced by an override) goes to the front of a list; an overridden task leaves the lists.
    Where the lists let an operator wait and nobody would work (:func:`hrc_core.cell.waiting_stalls`),
    the dispatcher gives it the copilot's choice (``fallbacks``)."""

    def __init__(self, cell: Cell, lists: dict[int, list[int]]):
        from .policies import FixedListPolicy
        self.cell = cell
        self.policy = FixedListPolicy(lists, decided_by="optimal")
        self.holder: dict[int, int] = {}
        """Task → the operator that last had it (by the lists or an override)."""
        self.displaced: set[int] = set()
        self.repairs = 0
        self.fallbacks = 0

    @property
    def lists(self) -> dict[int, list[int]]:
        """``HUMAN``/``COBOT`` → the tasks left in that operator's list, in order (the policy's own)."""
        return self.policy.lists

    def __call__(self, ep: Episode, op: int, cands: list[int]):
        return self.policy(ep, op, cands)

    def overridden(self, task: int, op: int, displaced: int | None) -> None:
        """A person gave ``task`` to ``op`` (it leaves the lists); ``displaced`` was ``op``'s task."""
        for v in self.lists.values():
            if task in v:
                v.remove(task)
        self.holder[task] = op
        if displaced is not None:
            self.holder[displaced] = op
            self.displaced.add(displaced)

    def reconcile(self, ep: Episode) -> None:
        """Put every task left, not in progress and in neither list at the front of one: a task
        displaced by an override back to its operator; one that failed or was infeasible to the
        other operator when it can complete it (and it is not closed to it), else back to the same;
        a task closed to its operator to the other."""
        listed = set(self.lists[HUMAN]) | set(self.lists[COBOT])
        left = ((1 << self.cell.n) - 1) & ~ep.removed & ~ep.busy
        for i in bits(left):
            if i in listed:
                continue
            op = self.holder.get(i, HUMAN)
            other = 1 - op
            if i in self.displaced:
                to = op if not ep.closed[op] & (1 << i) else other
            elif not ep.closed[other] & (1 << i) and self.cell.completes[other][i]:
                to = other
            else:
                to = op if not ep.closed[op] & (1 << i) else other
            self.displaced.discard(i)
            self.lists[to].insert(0, i)
            self.repairs += to != op
