"""The cells of the service: live sessions (:mod:`hrc_core.sessions`) reachable by a cell controller.

A cell is a live session with a public ``cell_id``, a secret key (only its
SHA-256 is stored; keys are compared in constant time) and a held flag, kept in
the run store's ``service_cells`` table; its events go to ``service_events``
with the answer each was given. :class:`CellRegistry` is transport-neutral:
the HTTP app and the OPC UA server call the same methods, from any thread
(one lock per cell orders a cell's events; different cells go in parallel).

Exactly once: an event carries the client's ``event_id``. Under the cell's
lock the stored log is read first: an ``event_id`` stored already answers
what it answered then and changes nothing (a different event under the same
``event_id`` is refused); otherwise the ``version`` is checked (any other
version than the cell's is :class:`Conflict`, with the current state), the
event is applied, and the session's new state and the event's row (with its
answer) are committed in one transaction before the answer leaves. A crash
before the commit leaves no trace of the event, so the client's retry applies
it once; a crash after it leaves the stored answer, so the retry gets it.

Errors carry what the faces need: :class:`NotFound`, :class:`Unauthorized`
(no key), :class:`Forbidden` (a wrong key), :class:`Conflict` (stale version,
held, finished or closed: with the current STATE), :class:`BadInput` (names the
field), :class:`Unavailable` (the store failed; details go to the log only).
"""
from __future__ import annotations

import hashlib
import hmac
import logging
import math
import secrets
import threading
from dataclasses import dataclass, field
from typing import Callable

from ..dispatch import DispatchError
from ..errors import InputError
from ..product import MAX_BYTES, parse_product
from ..sessions import (EVENT_TYPES, EventError, LiveError, LiveSession, cell_state, load_live, repair_plan_of,
                        run_method, start_from_run, start_live)
from ..settings import SKILLS, CellSettings
from ..store import LIVE_OPEN, DuplicateEvent, LiveConflict

log = logging.getLogger("hrc_core.service")

METHODS = ("best", "agents", "repair", "rolling", "copilot")
"""How a new cell is dispatched (SPEC §9)."""
DEFAULT_METHOD = "best"
KEY_BYTES = 32
"""Random bytes of a cell's secret key (43 URL-safe characters)."""
CELL_ID_BYTES = 8
"""Random bytes of a cell's public id (16 hex characters)."""
MAX_EVENT_ID = 128
MAX_TASK_ID = 200


class ServiceError(Exception):
    """An error with a message for the client (never a stack trace)."""

    status = 500

    def __init__(self, message: str, field: str | None = None, state: dict | None = None):
        super().__init__(message)
        self.message = message
        self.field = field
        self.state = state


class NotFound(ServiceError):
    status = 404


class Unauthorized(ServiceError):
    status = 401


class Forbidden(ServiceError):
    status = 403


class Conflict(ServiceError):
    status = 409


class BadInput(ServiceError):
    status = 422


class Unavailable(ServiceError):
    status = 503


def key_hash(key: str) -> str:
    """SHA-256 (hex) of a key: keys are 256-bit random tokens, so a plain hash is enough to store."""
    return hashlib.sha256(str(key).encode("utf-8", "surrogatepass")).hexdigest()


def key_matches(given: str | None, stored_sha256: str) -> bool:
    """Whether ``given`` is the key whose hash is stored, compared in constant time."""
    if not given:
        return False
    return hmac.compare_digest(key_hash(given), str(stored_sha256))


@dataclass
class _Cell:
    cell_id: str
    key_sha256: str
    session: LiveSession
    held: bool = False
    lock: threading.Lock = field(default_factory=threading.Lock)


@dataclass(frozen=True)
class NewCell:
    cell_id: str
    key: str
    live: str
    """The live session's key: the Live cell page opens the cell at ``?live=<this>``."""
    state: dict


Listener = Callable[[str, dict], None]


class CellRegistry:
    """The service's cells over one run store (see the module's text)."""

    def __init__(self, store, *, training=None):
        """``training``: the :class:`hrc_core.training.TrainingSettings` of method ``best`` (None: the
        defaults)."""
        self.store = store
        self.training = training
        self._cells: dict[str, _Cell] = {}
        self._lock = threading.Lock()
        self._listeners: list[Listener] = []

    # ---------------------------------------------------------------- notices
    def listen(self, listener: Listener) -> Callable[[], None]:
        """Call ``listener(cell_id, state)`` after every change of any cell (from the thread that made it);
        returns a function that stops it."""
        with self._lock:
            self._listeners.append(listener)

        def stop() -> None:
            with self._lock:
                if listener in self._listeners:
                    self._listeners.remove(listener)
        return stop

    def _notify(self, cell_id: str, state: dict) -> None:
        with self._lock:
            listeners = list(self._listeners)
        for fn in listeners:
            try:
                fn(cell_id, state)
            except Exception:  # noqa: BLE001 - a listener's trouble is its own
                log.exception("a state listener failed")

    # ---------------------------------------------------------------- loading
    def restore(self) -> list[str]:
        """Load every open cell of the store (a restarted service): their ids, oldest first."""
        try:
            records = self.store.list_cells(LIVE_OPEN)
        except Exception as exc:  # noqa: BLE001
            log.exception("the cells could not be listed")
            raise Unavailable("the store could not be read") from exc
        ids = []
        for r in records:
            try:
                self._load(r.cell_id)
                ids.append(r.cell_id)
            except ServiceError as exc:
                log.error("cell %s could not be restored: %s", r.cell_id, exc.message)
        return ids

    def _load(self, cell_id: str) -> _Cell:
        cell_id = str(cell_id)
        with self._lock:
            c = self._cells.get(cell_id)
        if c is not None:
            return c
        rec = self._record(cell_id)
        try:
            session = load_live(self.store, rec.live_key)
        except LiveError as exc:
            log.error("cell %s: %s", cell_id, exc)
            raise Unavailable("the cell's session could not be resumed from the store") from None
        with self._lock:
            return self._cells.setdefault(cell_id, _Cell(cell_id, rec.key_sha256, session, rec.held))

    def is_loaded(self, cell_id: str) -> bool:
        """Whether the cell is in memory now (its key can be checked without reading the store)."""
        with self._lock:
            return str(cell_id) in self._cells

    def cell_ids(self) -> list[str]:
        """The cells loaded now (every open one after :meth:`restore`)."""
        with self._lock:
            return list(self._cells)

    # ---------------------------------------------------------------- keys
    def authorize(self, cell_id: str, key: str | None) -> None:
        """NotFound, Unauthorized (no key) or Forbidden (a wrong one); nothing when ``key`` opens ``cell_id``."""
        stored = self._key_hash_of(cell_id)
        if not key:
            raise Unauthorized("this cell needs its key: Authorization: Bearer <key>")
        if not key_matches(key, stored):
            raise Forbidden("that is not this cell's key")

    def _key_hash_of(self, cell_id: str) -> str:
        """The stored hash of a cell's key: from memory, or from the store's row (a finished or unloaded
        cell's session is not rebuilt just to check a key)."""
        cell_id = str(cell_id)
        with self._lock:
            c = self._cells.get(cell_id)
        if c is not None:
            return c.key_sha256
        return self._record(cell_id).key_sha256

    def _record(self, cell_id: str):
        """The cell's row in the store: NotFound when there is none, Unavailable when it cannot be read."""
        if not cell_id or len(cell_id) > 40:
            raise NotFound("there is no such cell")
        try:
            rec = self.store.get_cell(cell_id)
        except Exception as exc:  # noqa: BLE001
            log.exception("cell %s could not be read", cell_id)
            raise Unavailable("the store could not be read") from exc
        if rec is None:
            raise NotFound("there is no such cell")
        return rec

    def key_opens(self, cell_id: str, key: str | None) -> bool:
        """True when ``key`` is ``cell_id``'s (False for an unknown cell too); never raises."""
        try:
            self.authorize(cell_id, key)
            return True
        except ServiceError:
            return False

    # ---------------------------------------------------------------- creating
    def create(self, *, product_csv: str | bytes | None = None, weights: dict | None = None,
               skill: str | None = None, method: str | None = None, run_id: int | None = None) -> NewCell:
        """A new cell (SPEC §9 ``POST /v1/cells``): dispatched by ``method`` on the product, or on stored
        run ``run_id``'s product and settings. BadInput names the field; nothing is stored then."""
        method = DEFAULT_METHOD if method is None else method
        if method not in METHODS:
            raise BadInput(f"method must be one of {', '.join(METHODS)}, got {str(method)[:40]!r}", "method")
        cell_id = secrets.token_hex(CELL_ID_BYTES)
        key = secrets.token_urlsafe(KEY_BYTES)
        cell = {"cell_id": cell_id, "key_sha256": key_hash(key)}
        try:
            if run_id is not None:
                session = self._create_from_run(run_id, method, cell, product_csv, weights, skill)
            else:
                session = self._create_on_product(product_csv, weights, skill, method, cell)
        except LiveError as exc:
            raise BadInput(str(exc), "run_id" if run_id is not None else "method") from None
        c = _Cell(cell_id, cell["key_sha256"], session)
        with self._lock:
            self._cells[cell_id] = c
        state = self._state(c)
        self._notify(cell_id, state)
        return NewCell(cell_id, key, session.id, state)

    def _create_on_product(self, product_csv, weights, skill, method, cell) -> LiveSession:
        if product_csv is None:
            raise BadInput("product_csv is needed (the product's CSV text), or run_id of a stored run",
                           "product_csv")
        data = product_csv.encode("utf-8") if isinstance(product_csv, str) else bytes(product_csv)
        if len(data) > MAX_BYTES:
            raise BadInput(f"product_csv is larger than {MAX_BYTES:,} bytes ({len(data):,})", "product_csv")
        try:
            product = parse_product(data, "product")
        except InputError as exc:
            raise BadInput(exc.report(20), "product_csv") from None
        settings = _settings(weights, skill)
        if method == "agents":
            raise BadInput("method agents dispatches with the trained agents of a stored run: give its run_id",
                           "method")
        try:
            from ..cell import Cell
            Cell(product, settings)            # a product the settings cannot run is the product's problem
        except InputError as exc:
            raise BadInput(exc.report(20), "product_csv") from None
        if method == "best":
            return self._start_best(product, data, settings, cell)
        return start_live(self.store, product, data, settings=settings,
                          mode=None if method == "copilot" else method, cell=cell)

    def _start_best(self, product, data: bytes, settings: CellSettings, cell) -> LiveSession:
        """The planning path (SPEC §5) on the product, then the plan it hands over dispatches: the exact
        plan with repair, the trained agents, or the copilot."""
        from ..cell import Cell
        from ..planning import best_plan
        try:
            res = best_plan(Cell(product, settings), self.training)
        except ValueError as exc:
            raise BadInput(f"no plan could be made: {exc}", "method") from None
        if res.method == "exact":
            return start_live(self.store, product, data, settings=settings, mode="repair",
                              repair_plan=repair_plan_of(res.plan), cell=cell)
        if res.method == "learned" and res.trained is not None:
            return start_live(self.store, product, data, agents_bytes=res.trained.to_bytes(), cell=cell)
        return start_live(self.store, product, data, settings=settings, cell=cell)

    def _create_from_run(self, run_id, method, cell, product_csv, weights, skill) -> LiveSession:
        if isinstance(run_id, bool) or not isinstance(run_id, int) or run_id < 1:
            raise BadInput(f"run_id must be a stored run's number, got {str(run_id)[:40]!r}", "run_id")
        for name, value in (("product_csv", product_csv), ("weights", weights), ("skill", skill)):
            if value is not None:
                raise BadInput(f"{name} comes from the stored run: give run_id or {name}, not both", name)
        try:
            record = self.store.get_run(run_id)
        except Exception as exc:  # noqa: BLE001
            log.exception("run %s could not be read", run_id)
            raise Unavailable("the store could not be read") from exc
        if record is None:
            raise BadInput(f"there is no stored run #{run_id}", "run_id")
        if method == "best":
            try:
                return start_from_run(self.store, run_id, cell=cell)
            except InputError as exc:
                raise BadInput(f"run #{run_id}'s product no longer reads: {exc.report(5)}", "run_id") from None
        product = parse_product(record.product_csv, record.product_name)
        if method == "agents":
            if not record.agents:
                raise BadInput(f"run #{run_id} has no trained agents", "run_id")
            return start_live(self.store, product, record.product_csv, agents_bytes=record.agents, run_id=run_id,
                              cell=cell)
        from ..plan import Plan
        settings = CellSettings.from_dict(Plan.from_json(record.plan_json).settings).nominal()
        repair_plan = None
        if method == "repair" and run_method(record) == "exact":
            repair_plan = repair_plan_of(Plan.from_json(record.plan_json))
        return start_live(self.store, product, record.product_csv, run_id=run_id, settings=settings,
                          mode=None if method == "copilot" else method, repair_plan=repair_plan, cell=cell)

    # ---------------------------------------------------------------- reading
    def _state(self, c: _Cell) -> dict:
        return cell_state(c.session, held=c.held, cell_id=c.cell_id)

    def _fresh(self, c: _Cell, rec=None) -> bool:
        """Bring a cell up to its stored version (the page or another process may have acted); True when
        it changed. Call under the cell's lock. ``rec``: its :class:`~hrc_core.store.CellRecord` just read."""
        try:
            if rec is None:
                rec = self.store.get_cell(c.cell_id)
            if rec is None:
                raise NotFound("there is no such cell")
            changed = rec.held != c.held or rec.version != c.session.version
            c.held = rec.held
            if rec.version != c.session.version:
                c.session.refresh(self.store)
            return changed
        except ServiceError:
            raise
        except LiveError as exc:
            log.error("cell %s: %s", c.cell_id, exc)
            raise Unavailable("the cell's session could not be read from the store") from None
        except Exception as exc:  # noqa: BLE001
            log.exception("cell %s could not be read", c.cell_id)
            raise Unavailable("the store could not be read") from exc

    def state(self, cell_id: str) -> dict:
        c = self._load(cell_id)
        with c.lock:
            changed = self._fresh(c)
            state = self._state(c)
        if changed:
            self._notify(c.cell_id, state)
        return state

    def plan(self, cell_id: str) -> dict:
        """The ``hrc-plan/2`` of what happened so far."""
        c = self._load(cell_id)
        with c.lock:
            self._fresh(c)
            plan = c.session.plan()
        return plan.to_dict()

    def events(self, cell_id: str) -> list[dict]:
        """The cell's stored event log (the exactly-once record)."""
        self._key_hash_of(cell_id)          # NotFound for no such cell; the session is not needed
        return self.store.cell_events(str(cell_id))

    def poll(self) -> list[str]:
        """Notice changes made elsewhere (the Live cell page, another process) to the loaded cells: one
        query; the cells that changed are brought up to date and their listeners told. Returns their ids."""
        with self._lock:
            loaded = dict(self._cells)
        if not loaded:
            return []
        try:
            stored = self.store.cell_versions()
        except Exception:  # noqa: BLE001 - tried again at the next poll
            log.exception("the cells could not be polled")
            return []
        changed = []
        for cell_id, c in loaded.items():
            r = stored.get(cell_id)
            if r is None or r == (c.session.version, c.held):
                continue
            try:
                self.state(cell_id)
                changed.append(cell_id)
            except ServiceError:
                pass
        return changed

    # ---------------------------------------------------------------- acting
    def event(self, cell_id: str, *, event_id: str, operator: str, type: str, task=None,
              time: float | None = None, version: int | None = None) -> dict:
        """Apply a cell controller's event exactly once and answer the cell's STATE (see the module's
        text). ``version`` None skips the version check (OPC UA's Report has none)."""
        event_id = _event_id(event_id)
        request = _request(operator, type, task, time, version)
        c = self._load(cell_id)
        with c.lock:
            try:
                stored, rec = self.store.cell_event_and_cell(c.cell_id, event_id)
            except Exception as exc:  # noqa: BLE001
                log.exception("cell %s: the event log could not be read", c.cell_id)
                raise Unavailable("the store could not be read") from exc
            if stored is not None:
                return _repeat(stored, request, event_id)
            if rec is None:
                raise NotFound("there is no such cell")
            self._fresh(c, rec)
            s = c.session
            if version is not None and version != s.version:
                raise Conflict(f"version {version} is not the cell's: it is at version {s.version}",
                               "version", self._state(c))
            if not s.is_open or s.finished:
                raise Conflict(f"the cell is {'finished' if s.finished else s.status}: it takes no more events",
                               None, self._state(c))
            if c.held:
                raise Conflict("the cell is held: it takes no events until it is unheld", None, self._state(c))

            answered: list[dict] = []

            def record(_version: int) -> dict:
                answered.append(self._state(c))         # the STATE after the event, stored with it
                return {"cell_id": c.cell_id, "event_id": event_id, "request": request, "answer": answered[-1]}
            try:
                s.event(self.store, operator, type, task, time, record, fresh=True)
            except EventError as exc:
                raise BadInput(str(exc), exc.field) from None
            except DispatchError as exc:
                raise BadInput(str(exc), _field_of(str(exc))) from None
            except DuplicateEvent:
                # another process stored it between our read and our write: its answer stands
                stored = self.store.get_cell_event(c.cell_id, event_id)
                if stored is None:
                    raise Unavailable("the event could not be stored") from None
                return _repeat(stored, request, event_id)
            except LiveError as exc:
                self._fresh(c)
                raise Conflict(f"the cell changed while this event was applied, so it was not: {exc}", None,
                               self._state(c)) from None
            state = answered[-1]
        self._notify(c.cell_id, state)
        if state["status"] != "open":
            self._forget(c.cell_id)         # a finished cell changes no more: read again from the store if asked
        return state

    def _forget(self, cell_id: str) -> None:
        with self._lock:
            self._cells.pop(cell_id, None)

    def hold(self, cell_id: str, held: bool = True) -> dict:
        """Hold (no events until unheld; PackML Held) or unhold a running cell; answers its STATE."""
        c = self._load(cell_id)
        with c.lock:
            self._fresh(c)
            s = c.session
            if not s.is_open or s.finished:
                raise Conflict(f"the cell is {'finished' if s.finished else s.status}: it cannot be "
                               f"{'held' if held else 'unheld'}", None, self._state(c))
            if c.held == held:
                return self._state(c)
            try:
                s.version = self.store.set_cell_held(c.cell_id, held, s.version)
            except LiveConflict:
                self._fresh(c)
                raise Conflict("the cell changed at the same moment; try again", None, self._state(c)) from None
            except Exception as exc:  # noqa: BLE001
                log.exception("cell %s could not be held", c.cell_id)
                raise Unavailable("the store could not be written") from exc
            c.held = held
            state = self._state(c)
        self._notify(c.cell_id, state)
        return state

    def close(self, cell_id: str) -> dict:
        """Close the cell (kept in the store, listed nowhere as open); answers its last STATE."""
        c = self._load(cell_id)
        with c.lock:
            self._fresh(c)
            if c.session.is_open and not c.session.finished:
                try:
                    c.session.close(self.store)
                    c.session.refresh(self.store)
                except Exception as exc:  # noqa: BLE001
                    log.exception("cell %s could not be closed", c.cell_id)
                    raise Unavailable("the store could not be written") from exc
            state = self._state(c)
        self._forget(c.cell_id)
        self._notify(c.cell_id, state)
        return state


# ---------------------------------------------------------------- checking input
def _settings(weights, skill) -> CellSettings:
    from ..rewards import PillarWeights
    kwargs = {}
    if weights is not None:
        if not isinstance(weights, dict):
            raise BadInput("weights must be an object with economic, social and environmental", "weights")
        unknown = sorted(set(weights) - {"economic", "social", "environmental"})
        if unknown:
            raise BadInput(f"weights has no {unknown[0][:40]!r}: economic, social and environmental only",
                           f"weights.{str(unknown[0])[:40]}")
        for k, v in weights.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BadInput(f"weights.{k} must be a number from 0 to 100, got {str(v)[:40]!r}", f"weights.{k}")
        try:
            kwargs["weights"] = PillarWeights(**{k: float(v) for k, v in weights.items()})
        except ValueError as exc:
            raise BadInput(f"weights: {exc}", "weights") from None
    if skill is not None:
        if skill not in SKILLS:
            raise BadInput(f"skill must be one of {', '.join(SKILLS)}, got {str(skill)[:40]!r}", "skill")
        kwargs["skill"] = skill
    return CellSettings(**kwargs)


def _event_id(event_id) -> str:
    if not isinstance(event_id, str) or not event_id.strip():
        raise BadInput("event_id must be a non-empty string, unique per event of the cell", "event_id")
    if len(event_id) > MAX_EVENT_ID:
        raise BadInput(f"event_id is longer than {MAX_EVENT_ID} characters", "event_id")
    return event_id


def _request(operator, kind, task, time, version) -> dict:
    """The event as stored (and compared with a retry's)."""
    if kind not in EVENT_TYPES:
        raise BadInput(f"type must be one of {', '.join(EVENT_TYPES)}, got {str(kind)[:40]!r}", "type")
    if operator not in ("human", "cobot"):
        raise BadInput(f"operator must be human or cobot, got {str(operator)[:40]!r}", "operator")
    if task is not None:
        if isinstance(task, bool) or not isinstance(task, (str, int)):
            raise BadInput("task must be a component id (a string)", "task")
        task = str(task)
        if len(task) > MAX_TASK_ID:
            raise BadInput(f"task is longer than {MAX_TASK_ID} characters", "task")
    if time is not None:
        if isinstance(time, bool) or not isinstance(time, (int, float)) or not math.isfinite(time) or time < 0:
            raise BadInput(f"time must be a finite number >= 0 (the cell's clock), got {str(time)[:40]!r}", "time")
        time = float(time)
    if version is not None and (isinstance(version, bool) or not isinstance(version, int)):
        raise BadInput("version must be an integer", "version")
    return {"operator": operator, "type": kind, "task": task, "time": time, "version": version}


def _repeat(stored: dict, request: dict, event_id: str) -> dict:
    if stored["request"] != request:
        raise BadInput(f"event_id {event_id[:40]!r} was used for another event of this cell; give each event "
                       "its own", "event_id")
    return stored["answer"]


def _field_of(message: str) -> str:
    """The event field a dispatcher's refusal is about."""
    m = message.lower()
    if m.startswith("time"):
        return "time"
    if "already stopped" in m or "not stopped" in m:   # a stop or a restart out of turn
        return "type"
    if "cobot is stopped" in m:                        # work given to a stopped cobot
        return "operator"
    if m.startswith("operator"):
        return "operator"
    return "task"
