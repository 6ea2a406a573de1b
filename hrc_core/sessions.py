"""Live sessions: one dispatching session of a cell on the floor, kept in the run store as it goes.

The one home of a live session's rules, driven by the Live cell page
(:mod:`hrc_core.dashboard.live` re-exports this module and adds the page's
formatting), the HTTP service and the OPC UA server (:mod:`hrc_core.service`).

A :class:`LiveSession` wraps a :class:`~hrc_core.dispatch.Dispatcher` (the
trained agents of a stored run, the copilot alone, or the repair or rolling
mode) with what is needed to keep it: its row in the store
(``live_sessions``, :mod:`hrc_core.store`), the version of that row, and the
wall-clock time of its start. The page's clock is the seconds since that
start; a cell controller gives its own clock's time with each event.

Every action first checks that the stored row is still at the version this
session loaded (another window or the service may have reported meanwhile)
and reloads it if not, then applies the action to the dispatcher and writes
``Dispatcher.to_dict()`` back in one commit (with the service's event row, when
there is one, in the same commit). An action the dispatcher refuses
(:class:`~hrc_core.dispatch.DispatchError`) changes nothing, here or in the
store; a write that fails puts the dispatcher back as it was stored.

Events (SPEC §9): :data:`EVENT_TYPES`. An assignment counts as started when
it is given, so ``started`` with the assigned task changes nothing;
``started`` with another task is the person's deviation (SPEC §3.3), taken as
an override; ``done``/``failed``/``infeasible`` are reports; ``stop`` and
``restart`` are the cobot's (``Dispatcher.stop``/``restart``, where the
dispatcher has them). :func:`cell_state` is the STATE a cell controller
reads: the assignments, their reasons in words, what is done and in
progress, the KPIs so far. Nothing here knows Streamlit, HTTP or OPC UA.
"""
from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import Callable, NamedTuple

from .cell import COBOT, OPERATORS
from .dispatch import Dispatcher, DispatchError
from .errors import InputError
from .plan import Plan
from .product import Product, parse_product
from .settings import CellSettings
from .store import LIVE_CLOSED, LIVE_FINISHED, LIVE_OPEN, DuplicateEvent, LiveConflict, LiveRecord, short_key

__all__ = ["LiveError", "EventError", "LiveSession", "InProgress", "start_live", "start_from_run", "load_live",
           "wall_clock", "waiting_reason", "override_options", "repair_plan_of", "cell_state", "reason_words",
           "packml_state", "EVENT_TYPES", "REPORTS", "CLOCK_DECIMALS"]

CLOCK_DECIMALS = 1
"""Reported times are the clock's seconds rounded to this many decimals."""
EVENT_TYPES = ("started", "done", "failed", "infeasible", "override", "stop", "restart")
"""What a cell controller may report (SPEC §9)."""
REPORTS = ("done", "failed", "infeasible")
PACKML = ("Idle", "Execute", "Held", "Complete", "Stopped")
"""A cell's state after PackML (SPEC §9): Idle before its first event, Execute while it runs, Held while
held, Complete once every component is done; Stopped (beyond the SPEC's four) once closed unfinished."""


def wall_clock() -> float:
    """Seconds since the epoch (sessions read the clock through this, so tests can set it)."""
    return time.time()


class InProgress(NamedTuple):
    """A task an operator is on now: who (``human``/``cobot``), the task's id, when it started."""
    operator: str
    task: str
    start: float


class LiveError(RuntimeError):
    """A live session that cannot be started, loaded or saved; the message is for people."""


class EventError(DispatchError):
    """An event that cannot be taken, naming the field at fault; nothing was changed."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


def _agents(agents_bytes: bytes | None, product: Product):
    if not agents_bytes:
        return None
    from .training import TrainedAgents   # torch: only when agents are used
    return TrainedAgents.load(agents_bytes, product)


@dataclass
class LiveSession:
    """A running (or finished) live session and its row in the store."""

    id: str
    """The session's key (a random token: its link's ``?live=``)."""
    dispatcher: Dispatcher
    product: Product
    product_csv: bytes
    run_id: int | None
    agents_bytes: bytes | None
    agents: object
    clock_start: float
    version: int
    status: str = LIVE_OPEN

    # ---------------------------------------------------------------- reading
    @property
    def source(self) -> str:
        mode = self.dispatcher.mode
        if mode == "repair":
            return "repair (the optimal plan, repaired as the cell goes)"
        if mode == "rolling":
            return "rolling re-optimisation"
        return (f"the trained agents of run #{self.run_id}" if self.agents is not None and self.run_id is not None
                else "trained agents" if self.agents is not None else "the copilot alone")

    @property
    def method(self) -> str:
        """``repair``, ``rolling``, ``agents`` or ``copilot`` (:attr:`Dispatcher.method`)."""
        return self.dispatcher.method

    @property
    def name(self) -> str:
        """How the session is named to people: the first characters of its key."""
        return short_key(self.id)

    @property
    def finished(self) -> bool:
        return self.dispatcher.finished

    @property
    def is_open(self) -> bool:
        return self.status == LIVE_OPEN

    def elapsed(self, now: float | None = None) -> float:
        """Seconds since the start by the wall clock (never negative)."""
        return max(0.0, (wall_clock() if now is None else now) - self.clock_start)

    def clock_time(self, now: float | None = None) -> float:
        """The time an action now is recorded at: the clock, rounded, and never before the last event."""
        return max(round(self.elapsed(now), CLOCK_DECIMALS), float(self.dispatcher.ep.time))

    def state(self) -> dict:
        return self.dispatcher.state()

    def plan(self) -> Plan:
        return self.dispatcher.to_plan()

    @property
    def last_event_time(self) -> float:
        """The clock's time of the last report or override (0 before the first)."""
        return float(self.dispatcher.ep.time)

    def moving_clock(self, now: float | None = None) -> float | None:
        """The clock now while the cell works; None once it stands still (finished or closed)."""
        return self.clock_time(now) if not self.finished and self.is_open else None

    def in_progress(self) -> list[InProgress]:
        """The tasks in progress, person first (none once the session stands still)."""
        d = self.dispatcher
        if d.finished or not self.is_open:
            return []
        return [InProgress(OPERATORS[op], d.cell.task_id(a.task), a.start)
                for op, a in enumerate(d.ep.current) if a is not None]

    # ---------------------------------------------------------------- acting
    def refresh(self, store) -> bool:
        """Reload from the store when another window changed the session; True when it did."""
        v = store.live_version(self.id)
        if v is None:
            raise LiveError(f"live session {self.name} is no longer in the database")
        if v == self.version:
            return False
        record = store.get_live(self.id)
        if record is None:
            raise LiveError(f"live session {self.name} is no longer in the database")
        self._replace(_rebuild(record))
        return True

    def _replace(self, other: "LiveSession") -> None:
        self.__dict__.update(other.__dict__)

    def report(self, store, operator: str, task: str, outcome: str, now: float | None = None) -> dict:
        """``operator`` finished (``done``) or failed ``task`` at the clock's time; stored at once."""
        return self._act(store, lambda d, t: d.report(operator, task, outcome, t), self.clock_time(now))

    def override(self, store, operator: str, task: str, now: float | None = None) -> dict:
        """A person gives ``task`` to ``operator`` at the clock's time; stored at once."""
        return self._act(store, lambda d, t: d.override(operator, task, t), self.clock_time(now))

    def stop(self, store, now: float | None = None) -> dict:
        """The cobot stopped at the clock's time (SPEC §3.3): its task is interrupted; stored at once."""
        return self._act(store, lambda d, t: d.stop(t), self.clock_time(now))

    def restart(self, store, now: float | None = None) -> dict:
        """The stopped cobot works again at the clock's time; stored at once."""
        return self._act(store, lambda d, t: d.restart(t), self.clock_time(now))

    def undo(self, store, now: float | None = None) -> dict:
        """Take back the last report or override (stored at once); returns that event.

        The session is rebuilt from its events without the last one, so the
        assignments are those before it. Only an open session can be changed.
        """
        def action(d: Dispatcher, _t):
            data = d.to_dict()
            if not data["events"] or data["events"][-1].get("event") == "start":
                raise DispatchError("there is nothing to undo yet")
            last = data["events"][-1]
            data["events"] = data["events"][:-1]
            self.dispatcher = Dispatcher.resume(self.product, data, self.agents)
            return last
        return self._act(store, action, None)

    def last_event(self) -> dict | None:
        """The last report or override (what :meth:`undo` would take back), or None."""
        events = self.dispatcher.events
        return events[-1] if events and events[-1].get("event") != "start" else None

    def event(self, store, operator: str, kind: str, task=None, time: float | None = None,
              record: Callable[[int], dict] | None = None, fresh: bool = False) -> bool:
        """A cell controller's event (SPEC §9; :data:`EVENT_TYPES`) at ``time`` on the cell's clock
        (None: a report's nominal end, an override's last event time); stored at once.

        Returns True when the session changed (a new version), False for ``started`` with the
        assigned task (nothing to change). ``record(version)`` gives the service's event row for
        the version the session is at after the event; it is stored in the same transaction
        (:class:`hrc_core.store.DuplicateEvent` when its ``event_id`` is stored already).
        Raises :class:`EventError` (naming the field) or :class:`LiveError`; nothing changes then.
        ``fresh``: the caller has just brought the session up to its stored version (under its own
        lock), so it is not read again; a change made since is still caught by the save's version check.
        """
        action = self.event_action(operator, kind, task)
        if action is None:
            if self.status != LIVE_OPEN:
                raise DispatchError(f"live session {self.name} is {self.status}: nothing more can be reported")
            if record is not None:
                store.add_cell_event(record(self.version), self.version)
            return False
        self._act(store, action, time, record, fresh=fresh)
        return True

    def event_action(self, operator: str, kind: str, task=None):
        """The dispatcher call an event makes (None: nothing to change); :class:`EventError` when
        the event cannot be taken as it stands."""
        if kind not in EVENT_TYPES:
            raise EventError("type", f"type must be one of {', '.join(EVENT_TYPES)}, got {str(kind)[:40]!r}")
        if operator not in OPERATORS:
            raise EventError("operator", f"operator must be human or cobot, got {str(operator)[:40]!r}")
        d = self.dispatcher
        if kind in ("stop", "restart"):
            if operator != "cobot":
                raise EventError("operator", f"{kind} is the cobot's (SPEC §3.3): operator must be cobot")
            return lambda dd, t: getattr(dd, kind)(t)
        if task is None or (isinstance(task, str) and not task.strip()):
            raise EventError("task", f"a {kind} event needs the task's id")
        task = str(task)
        if kind in REPORTS:
            return lambda dd, t: dd.report(operator, task, kind, t)
        if kind == "override":
            return lambda dd, t: dd.override(operator, task, t)
        # started: the assignment counts as started when it is given
        if d.started and not d.finished and d.assignments().get(operator) == task:
            return None
        if operator == "cobot":
            now = d.assignments().get("cobot")
            raise EventError("task", f"the cobot starts only the task it is assigned ({now or 'none: it waits'}); "
                                     "to give it another, send an override")
        return lambda dd, t: dd.override(operator, task, t)      # the person's deviation (SPEC §3.3)

    def _act(self, store, action, time, record=None, fresh: bool = False):
        if not fresh:
            try:
                self.refresh(store)
            except LiveError:
                raise
            except Exception as exc:  # noqa: BLE001 - the database, unreachable or locked
                raise LiveError(f"the database could not be read, so nothing was recorded: {exc}") from None
        if self.status != LIVE_OPEN:
            raise DispatchError(f"live session {self.name} is {self.status}: nothing more can be reported")
        before = self.dispatcher.to_dict()
        result = action(self.dispatcher, time)      # DispatchError: nothing changed
        status = LIVE_FINISHED if self.dispatcher.finished else LIVE_OPEN
        try:
            event = None
            if record is not None:
                old_status, self.status, self.version = self.status, status, self.version + 1
                try:
                    event = record(self.version)
                finally:
                    self.status, self.version = old_status, self.version - 1
            self.version = store.save_live(self.id, self.dispatcher.to_dict(), self.version, status, event=event)
        except LiveConflict:
            record_ = store.get_live(self.id)
            if record_ is None:
                raise LiveError(f"live session {self.name} is no longer in the database") from None
            self._replace(_rebuild(record_))
            raise LiveError("another window changed this live session at the same moment; its state is "
                            "shown now, try again") from None
        except Exception as exc:
            self.dispatcher = Dispatcher.resume(self.product, before, self.agents)
            if isinstance(exc, DuplicateEvent):
                raise
            raise LiveError(f"the live session could not be saved, so nothing was recorded: {exc}") from None
        self.status = status
        return result

    def close(self, store) -> None:
        """Close an unfinished session (kept in the database, no longer offered to resume)."""
        store.close_live(self.id)
        self.status = LIVE_CLOSED


def start_live(store, product: Product, product_csv: bytes, *, agents_bytes: bytes | None = None,
               run_id: int | None = None, settings: CellSettings | None = None, mode: str | None = None,
               now: float | None = None, repair_plan: dict | None = None, cell: dict | None = None) -> LiveSession:
    """A new session: the dispatcher is built and started, and the session is stored (clock at 0).

    ``mode``: None (the agents if given, else the copilot), ``repair`` (the optimal plan is solved
    here, within :data:`hrc_core.dispatch.REPAIR_TIME_LIMIT` seconds) or ``rolling``. ``cell``: the
    service's ``{"cell_id", "key_sha256"}``, stored with the session in one transaction."""
    try:
        agents = _agents(agents_bytes, product)
        d = Dispatcher(product, agents, None if agents is not None else settings, mode, repair_plan=repair_plan)
    except (InputError, DispatchError) as exc:
        raise LiveError(_message(exc)) from None
    d.start()
    clock_start = wall_clock() if now is None else now
    try:
        live_id = store.add_live(product_name=product.name, product_csv=product_csv, dispatch=d.to_dict(),
                                 clock_start=clock_start, components=product.n, run_id=run_id,
                                 agents=agents_bytes or None, status=LIVE_FINISHED if d.finished else LIVE_OPEN,
                                 **({"cell": cell} if cell is not None else {}))
    except Exception as exc:  # noqa: BLE001 - nothing kept means no live session
        raise LiveError(f"the live session could not be stored: {exc}") from None
    return LiveSession(live_id, d, product, product_csv, run_id, agents_bytes or None, agents, clock_start, 1,
                       LIVE_FINISHED if d.finished else LIVE_OPEN)


def run_method(record) -> str:
    """The method of the plan a stored run handed over (SPEC §5): ``exact``, ``learned`` or ``copilot``."""
    try:
        return json.loads(record.plan_json)["settings"].get("method", "learned")
    except (ValueError, KeyError, TypeError, AttributeError):
        return "learned"                    # a run stored before the planning path: its plan is learned


def start_from_run(store, run_id: int, cell: dict | None = None) -> LiveSession:
    """A new live session on stored run ``run_id``'s product, dispatched by the plan that run handed over
    (SPEC §5): the exact plan played with repair, the trained agents, or the copilot alone.

    Raises LiveError when the run is gone or has neither agents nor an exact plan (an InputError when
    its product no longer reads).
    """
    record = store.get_run(int(run_id))
    if record is None:
        raise LiveError("that run is no longer in the history")
    product = parse_product(record.product_csv, record.product_name)
    method = run_method(record)
    extra = {"cell": cell} if cell is not None else {}
    if method in ("exact", "copilot"):
        plan = Plan.from_json(record.plan_json)
        settings = CellSettings.from_dict(plan.settings)
    if method == "exact":
        return start_live(store, product, record.product_csv, run_id=record.id, settings=settings, mode="repair",
                          repair_plan=repair_plan_of(plan), **extra)
    if method == "copilot":
        return start_live(store, product, record.product_csv, run_id=record.id, settings=settings, **extra)
    if not record.agents:
        raise LiveError(f"run #{record.id} has no trained agents")
    return start_live(store, product, record.product_csv, agents_bytes=record.agents, run_id=record.id, **extra)


def repair_plan_of(plan: Plan) -> dict:
    """A plan's completed attempts as the repair mode's per-operator lists (in start order)."""
    done = sorted((a for a in plan.attempts if a.completed), key=lambda a: (a.start, a.operator != "human"))
    status = str((plan.settings or {}).get("status", "FEASIBLE"))
    return {"status": status if status in ("OPTIMAL", "FEASIBLE") else "FEASIBLE",
            "lists": {op: [a.task for a in done if a.operator == op] for op in ("human", "cobot")},
            "solve_seconds": 0.0, "note": "the exact plan of the run it was started from"}


def load_live(store, live_id: str) -> LiveSession:
    """The stored session whose key is ``live_id``, resumed where it was (its events replayed)."""
    live_id = str(live_id).strip()
    if live_id.isdigit():
        raise LiveError(f"'{live_id}' is a live-session number from before sessions had secret links; numbers "
                        "no longer open a session: use the session's new link, or start a new session")
    if not live_id or len(live_id) > 64:
        raise LiveError("that is not the link of a live session")
    try:
        record = store.get_live(live_id)
    except Exception as exc:  # noqa: BLE001 - the database, unreachable or locked
        raise LiveError(f"live session {short_key(live_id)} could not be read from the database: {exc}") from None
    if record is None:
        raise LiveError(f"there is no live session {short_key(live_id)} in the database")
    return _rebuild(record)


def _rebuild(record: LiveRecord) -> LiveSession:
    try:
        product = parse_product(record.product_csv, record.product_name)
        agents = _agents(record.agents, product)
        d = Dispatcher.resume(product, record.dispatch, agents)
    except (InputError, DispatchError, KeyError, TypeError) as exc:
        raise LiveError(f"live session {short_key(record.id)} cannot be resumed: {_message(exc)}") from None
    return LiveSession(record.id, d, product, record.product_csv, record.run_id, record.agents, agents,
                       record.clock_start, record.version, record.status)


def _message(exc: Exception) -> str:
    return exc.report(5) if isinstance(exc, InputError) else str(exc)


def _op(operator: str) -> int:
    return OPERATORS.index(operator)


# ---------------------------------------------------------------- what a session says
def override_options(d: Dispatcher, operator: str) -> list[str]:
    """Tasks an override may give ``operator`` now: eligible, not the other operator's, not closed
    to this one, and not its current task (``Episode.open_tasks``, the rule
    :meth:`Dispatcher.override` applies)."""
    if not d.started or d.finished:
        return []
    return [d.cell.task_id(i) for i in d.ep.open_tasks(_op(operator))]


def waiting_reason(d: Dispatcher, operator: str) -> str:
    """Why an operator without a task waits, in plain words (the session is not finished)."""
    options = override_options(d, operator)
    who = "the person" if operator == "human" else "the cobot"
    if not options:
        return (f"Waiting: no task is open to {who} now (every eligible task is taken or closed to {who}). "
                f"It gets one at the next report.")
    cell = d.cell
    index = {c.id: i for i, c in enumerate(cell.product.components)}
    if operator == "cobot":
        suits = [t for t in options if cell.difficulty_class[index[t]] == 0 and cell.completes[COBOT][index[t]]]
        if not suits:
            return ("Waiting (inactive mode): the cobot works only while a Low-difficulty task it can do is open, "
                    f"and none of the {len(options)} open task(s) is. It checks again at the next report; an "
                    "override can give it one.")
    if d.repair is not None:
        mine = d.repair.lists[_op(operator)]
        nxt = f"task {cell.task_id(mine[0])}, not open yet" if mine else "none: its list is done"
        return (f"Waiting for the plan: the {who}'s next planned task is {nxt}; the {len(options)} task(s) open to "
                f"{who} now are planned for the other operator. An override can give one.")
    decider = "learned agent" if d.agents is not None else "copilot"
    return (f"The {decider} chose to wait, though {len(options)} task(s) are open to {who}: waiting scored "
            f"higher than taking any of them now (a better task is expected when the other operator "
            f"finishes). An override can give one.")


def reason_words(d: Dispatcher, operator: str, status: str = LIVE_OPEN) -> str:
    """Why ``operator`` has its task now (or why it waits), in one sentence for people."""
    if d.finished:
        return "Finished: every component is done."
    if status != LIVE_OPEN:
        return "Closed unfinished: nothing more is assigned."
    a = d.ep.current[_op(operator)]
    if operator == "cobot" and a is None and getattr(d, "cobot_stopped", False):
        return "Stopped: the cobot gets no task until it restarts (a restart event)."
    if a is None:
        return waiting_reason(d, operator)
    tid = d.cell.task_id(a.task)
    name = d.cell.product.components[a.task].name
    what = f"Task {tid}" + (f" ({name})" if name else "")
    cands = [c for c in d.reasons.get(operator, []) if c.task != tid]
    if a.decided_by == "person":
        return f"{what}: chosen by a person (an override or the person's own choice)."
    if a.decided_by == "optimal":
        then = ", ".join(c.task for c in cands[:2])
        return f"{what}: next on the optimal plan's list for {_who(operator)}" + (f" (then {then})." if then else ".")
    if d.mode == "rolling":
        return f"{what}: the first task the plan re-optimised at this event gives {_who(operator)}."
    if a.decided_by == "rl":
        mine = next((c for c in d.reasons.get(operator, []) if c.task == tid), None)
        q = f" (Q-value {mine.q_value:.3g})" if mine is not None and mine.q_value is not None else ""
        nxt = "; next: " + ", ".join(f"{c.task} at {c.q_value:.3g}" for c in cands[:2] if c.q_value is not None) \
            if cands else ""
        return f"{what}: the trained agent's highest-valued task now{q}{nxt}."
    mine = next((c for c in d.reasons.get(operator, []) if c.task == tid), None)
    eff = f" (effectiveness {mine.effectiveness:.3g})" if mine is not None and mine.effectiveness is not None else ""
    fallback = " where the plan would have left both operators idle" if d.repair is not None else ""
    nxt = "; next: " + ", ".join(f"{c.task} at {c.effectiveness:.3g}" for c in cands[:2]
                                 if c.effectiveness is not None) if cands else ""
    return f"{what}: the fuzzy copilot's most effective task for {_who(operator)} now{eff}{fallback}{nxt}."


def _who(operator: str) -> str:
    return "the person" if operator == "human" else "the cobot"


def packml_state(s: LiveSession, held: bool = False) -> str:
    """The cell's state after PackML (:data:`PACKML`)."""
    if s.finished:
        return "Complete"
    if s.status == LIVE_CLOSED:
        return "Stopped"
    if held:
        return "Held"
    return "Idle" if not s.last_event() else "Execute"


def cell_state(s: LiveSession, *, held: bool = False, cell_id: str | None = None) -> dict:
    """The STATE of SPEC §9 (``version``, ``assignments``, ``reasons`` in words, ``done``,
    ``in_progress``, ``finished``, ``kpis``) and this project's additions: ``cell_id``, ``packml``
    (:func:`packml_state`), ``held``, ``status`` (open, finished or closed), ``time`` (the last
    event's), ``method``, ``open`` (the tasks open to each operator: what a deviation or an
    override may choose) and ``attempts`` (how many are recorded)."""
    d = s.dispatcher
    st = d.state()
    running = s.is_open and not d.finished
    return {
        **({"cell_id": cell_id} if cell_id is not None else {}),
        "version": int(s.version),
        "assignments": d.assignments() if running else {"human": None, "cobot": None},
        "reasons": {op: reason_words(d, op, s.status) for op in OPERATORS},
        "done": st["done"],
        "in_progress": st["in_progress"] if running else {"human": None, "cobot": None},
        "finished": bool(d.finished),
        "kpis": d.to_plan().kpis,
        "packml": packml_state(s, held),
        "held": bool(held),
        "status": s.status,
        "time": float(d.ep.time),
        "method": d.method,
        "open": {op: override_options(d, op) if running else [] for op in OPERATORS},
        "attempts": len(st["log"]),
        "cobot_stopped": bool(getattr(d, "cobot_stopped", False)),
    }
