"""Live dispatch: the trained agents (or the copilot alone) allocate tasks in a running cell (SPEC §7).

A :class:`Dispatcher` keeps one :class:`~hrc_core.cell.Episode` of the one
simulator, but the outcomes come from the cell on the floor: ``report`` says
that an operator finished (``done``) or failed a task, at a measured time, and
the next assignments follow the cell's rules (eligibility, the cobot's modes,
a failed cobot task moving to the person) applied by ``cell.py`` itself.
Every assignment carries its reasons: the top three candidates with the
agent's Q-values and the copilot's effectiveness.

The session is a list of events (start, reports, overrides); :meth:`to_dict`
stores it and :meth:`Dispatcher.resume` replays it, so a reload or a server
restart resumes where it was.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .cell import COBOT, HUMAN, OPERATORS, Cell, Episode
from .plan import Plan, make_plan
from .policies import Copilot
from .product import Product, bits
from .settings import CellSettings

OUTCOMES = ("done", "failed")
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
                 mode: str | None = None):
        """``mode``: None (the agents if given, else the copilot) or ``rolling`` (re-solve the
        exact model at every event, SPEC §3.2; the agents, if given, only supply the settings)."""
        if mode not in (None, "rolling"):
            raise DispatchError(f"mode must be rolling or None, got {mode!r}")
        if agents is not None:
            if agents.cell.product.sha256 != product.sha256:
                raise DispatchError("these agents were trained for another product")
            base = agents.cell.settings
        else:
            base = settings or CellSettings()
        # the plan for the floor is nominal: outcomes and times come from reports
        self.cell = Cell(product, base.replace(variable_times=False, failures=False))
        self.product = product
        self.agents = agents
        self.copilot = Copilot(self.cell)
        self.mode = mode
        self.rolling = None
        if mode == "rolling":
            from .policies import RollingPolicy
            self.rolling = RollingPolicy(self.cell)
        self.ep: Episode = self.cell.episode()
        self.events: list[dict] = []
        self.reasons: dict[str, list[Candidate]] = {"human": [], "cobot": []}
        self.started = False

    # ---------------------------------------------------------------- deciding
    def _policy(self, ep: Episode, op: int, cands: list[int]):
        eff = self.copilot.effectiveness[op]
        if self.rolling is not None:
            choice = self.rolling(ep, op, cands)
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

    def _assign(self) -> dict:
        for op in (HUMAN, COBOT):
            if self.ep.current[op] is None:
                self.reasons[OPERATORS[op]] = []
        self.ep.offer(self._policy)
        return self.assignments()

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
        return self._assign()

    def report(self, operator: str, task, outcome: str, time: float | None = None) -> dict:
        """``operator`` finished ``task`` (``done``) or could not (``failed``), at ``time``
        seconds from the start (default: the nominal end). Returns the next assignments."""
        op, i = self._check(operator, task)
        if outcome not in OUTCOMES:
            raise DispatchError(f"outcome must be done or failed, got {outcome!r}")
        current = self.ep.current[op]
        if current is None or current.task != i:
            doing = self.cell.task_id(current.task) if current else "nothing"
            raise DispatchError(f"task {task} is not assigned to the {operator} (it is doing {doing})")
        end = current.end if time is None else _seconds(time)
        if not end >= current.start:
            raise DispatchError(f"time {time} is before the task started ({current.start:g})")
        completed = outcome == "done"
        att = self.ep.resolve(op, i, completed, outcome, current.start, end, current.decided_by)
        self.ep.move_clock(max(self.ep.time, end))
        self.ep.finish(op, att)
        self.events.append({"event": "report", "operator": operator, "task": str(task), "outcome": outcome,
                            "time": end})
        return self._assign()

    def override(self, operator: str, task, time: float | None = None) -> dict:
        """A person chooses ``task`` for ``operator`` instead (recorded as ``decided_by: person``)."""
        op, i = self._check(operator, task)
        current = self.ep.current[op]
        now = self.ep.time if time is None else _seconds(time)
        if current is not None and current.task == i:
            raise DispatchError(f"task {task} is already the {operator}'s")
        if i not in self.ep.open_tasks(op):
            raise DispatchError(f"task {task} is not open to the {operator} now")
        if now < self.ep.time:
            raise DispatchError(f"time {time} is before the last event ({self.ep.time:g})")
        self.ep.cancel(op)
        self.ep.move_clock(now)
        start = current.start if current is not None and time is None else now
        units = self.cell.units[op][i] * self.cell.scale[op][i]
        completes = self.cell.completes[op][i]
        att = self.ep.resolve(op, i, completes, "done" if completes else "infeasible", start, start + units, "person")
        self.ep.begin(att)
        self.reasons[operator] = []
        self.events.append({"event": "override", "operator": operator, "task": str(task), "time": time})
        return self._assign()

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
        }

    def _attempt_dict(self, a) -> dict:
        return {"task": self.cell.task_id(a.task), "operator": OPERATORS[a.operator], "start": a.start,
                "end": a.end, "completed": a.completed, "outcome": a.outcome, "quality": a.quality,
                "reward": a.reward, "tool_change": a.tool_change, "decided_by": a.decided_by}

    def to_plan(self) -> Plan:
        """The executed log as a plan (SPEC §5); its times were measured."""
        return make_plan(self.cell, self.ep.attempts, {"policy": "live", "measured": True,
                                                       "dispatcher": "rolling" if self.mode else ("rl" if self.agents else "fuzzy")})

    # ---------------------------------------------------------------- resuming
    def to_dict(self) -> dict:
        return {"format": DISPATCH_FORMAT, "product_sha256": self.product.sha256,
                "settings": self.cell.settings.to_dict(), "agents": self.agents is not None,
                "mode": self.mode, "events": list(self.events)}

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
        d = cls(product, agents, None if agents else CellSettings.from_dict(data["settings"]), data.get("mode"))
        for e in data["events"]:
            if e["event"] == "start":
                d.start()
            elif e["event"] == "report":
                d.report(e["operator"], e["task"], e["outcome"], e["time"])
            elif e["event"] == "override":
                d.override(e["operator"], e["task"], e["time"])
        return d
