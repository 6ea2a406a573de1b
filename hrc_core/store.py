"""The run history: every finished run, kept in a database through SQLAlchemy 2.

One row per run holds everything needed to reopen it: the product's CSV
bytes, the settings, the plan (``hrc-plan/1`` JSON), its KPIs, the KPIs of the
plans it was compared with, and the trained agents. Each run is written in
one transaction, committed at once, so a crash or a killed server later loses
no finished run. A SQLite file is kept in write-ahead-log mode (WAL): pages
read while a run is written, and ``kill -9`` mid-write leaves it intact.

The database is named by a URL: ``HRC_DATABASE_URL`` in the environment, or
``sqlite:///runs.sqlite`` (a file in the working directory). PostgreSQL is a
URL away (``postgresql+psycopg://user:pass@host/db``, with its driver
installed). Nothing here knows Streamlit.

A second table, ``live_sessions``, keeps the live cell's sessions as they go
(the Live cell page): one row per session with its product CSV, the trained
agents it dispatches with (a copy, so the session outlives its run), the
``Dispatcher.to_dict()`` JSON, the wall-clock time of its start and a
version number. Every save is one committed transaction that succeeds only
when the row still has the version the caller loaded
(:class:`LiveConflict` otherwise), so two windows on one session cannot
overwrite each other's reports. A session is known by its ``key``, a random
URL-safe token (:func:`secrets.token_urlsafe`, 192 bits): the page's link
carries it, and nobody can reach a session by guessing. A database from
before keys has them added (and filled in for its sessions) when opened;
the old session numbers open nothing.

Two more tables serve the cell service (SPEC §9, :mod:`hrc_core.service`):
``service_cells`` gives a live session a public ``cell_id``, the SHA-256 of
its secret key (the key itself is never stored) and whether it is held;
``service_events`` is the stored event log, one row per accepted event with
the client's ``event_id`` (unique per cell), the request and the answer
given. A live session's new state and its event row are written in one
transaction (:meth:`RunStore.save_live` with ``event=``), so an event is
either applied and logged with its answer or not there at all.
"""
from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import secrets
import threading
from dataclasses import dataclass

from sqlalchemy import (JSON, Boolean, DateTime, Float, Integer, LargeBinary, String, Text, UniqueConstraint,
                        create_engine, bindparam, delete, event, func, insert, inspect, select, text, update)
from sqlalchemy.exc import IntegrityError
from sqlalchemy.engine import make_url
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column

ENV_VAR = "HRC_DATABASE_URL"
DEFAULT_URL = "sqlite:///runs.sqlite"


def database_url() -> str:
    """The database URL: ``$HRC_DATABASE_URL`` or the default local SQLite file."""
    return os.environ.get(ENV_VAR, "").strip() or DEFAULT_URL


class Base(DeclarativeBase):
    pass


class RunRow(Base):
    __tablename__ = "runs"
    __table_args__ = {"sqlite_autoincrement": True}   # a deleted run's id is never given again

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True), index=True)
    product_name: Mapped[str] = mapped_column(String(200))
    product_sha256: Mapped[str] = mapped_column(String(64))
    components: Mapped[int] = mapped_column(Integer)
    product_csv: Mapped[bytes] = mapped_column(LargeBinary)
    cell_settings: Mapped[dict] = mapped_column(JSON)
    training_settings: Mapped[dict] = mapped_column(JSON)
    plan_json: Mapped[str] = mapped_column(Text)
    kpis: Mapped[dict] = mapped_column(JSON)
    comparisons: Mapped[dict] = mapped_column(JSON)
    agents: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    stopped: Mapped[bool] = mapped_column(Boolean, default=False)
    wall_seconds: Mapped[float] = mapped_column(Float, default=0.0)


@dataclass(frozen=True)
class RunSummary:
    """A run as listed: no blobs."""

    id: int
    created_at: dt.datetime
    product_name: str
    components: int
    weights: dict
    skill: str
    episodes: int
    kpis: dict
    stopped: bool
    wall_seconds: float

    def label(self) -> str:
        w = self.weights
        return (f"#{self.id} {self.created_at:%Y-%m-%d %H:%M} {self.product_name} "
                f"(E{w.get('economic', '?')}/S{w.get('social', '?')}/Env{w.get('environmental', '?')}, "
                f"{self.skill}, {self.episodes} ep.)")


@dataclass(frozen=True)
class RunRecord:
    """A run with everything stored for it."""

    id: int
    created_at: dt.datetime
    product_name: str
    product_sha256: str
    product_csv: bytes
    cell_settings: dict
    training_settings: dict
    plan_json: str
    kpis: dict
    comparisons: dict
    agents: bytes | None
    stopped: bool
    wall_seconds: float


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


class LiveConflict(RuntimeError):
    """The live session was changed (or closed) elsewhere since it was loaded; nothing was written."""


LIVE_OPEN, LIVE_FINISHED, LIVE_CLOSED = "open", "finished", "closed"
"""Status of a live session: still running, every task done, or closed by a person unfinished."""


class LiveSessionRow(Base):
    __tablename__ = "live_sessions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    """The row's number: internal only (never in a URL or on a page)."""
    key: Mapped[str | None] = mapped_column(String(64), unique=True, index=True, nullable=True)
    """The session's public id: a random token, the ``?live=`` of its link."""
    created_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True), index=True)
    updated_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True))
    clock_start: Mapped[float] = mapped_column(Float)
    """Wall-clock time of the start (seconds since the epoch): the session's clock counts from it."""
    run_id: Mapped[int | None] = mapped_column(Integer, nullable=True)
    """The stored run whose agents dispatch (None: the copilot alone). Not a foreign key: deleting
    the run keeps the session, which has its own copy of the agents."""
    product_name: Mapped[str] = mapped_column(String(200))
    product_sha256: Mapped[str] = mapped_column(String(64))
    components: Mapped[int] = mapped_column(Integer)
    product_csv: Mapped[bytes] = mapped_column(LargeBinary)
    agents: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)
    dispatch: Mapped[dict] = mapped_column(JSON)
    """``Dispatcher.to_dict()``: the settings and every event so far."""
    events: Mapped[int] = mapped_column(Integer, default=0)
    status: Mapped[str] = mapped_column(String(16), index=True, default=LIVE_OPEN)
    version: Mapped[int] = mapped_column(Integer, default=1)


class ServiceCellRow(Base):
    """A live session reachable through the cell service: its public id, its key's hash, held or not."""
    __tablename__ = "service_cells"

    cell_id: Mapped[str] = mapped_column(String(40), primary_key=True)
    live_key: Mapped[str] = mapped_column(String(64), unique=True, index=True)
    """The ``live_sessions.key`` of its session."""
    key_sha256: Mapped[str] = mapped_column(String(64))
    """SHA-256 (hex) of the cell's secret key; the key itself is never stored."""
    created_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True))
    held: Mapped[bool] = mapped_column(Boolean, default=False)


class ServiceEventRow(Base):
    """One accepted event of a cell, with the answer it was given (the service's exactly-once log)."""
    __tablename__ = "service_events"
    __table_args__ = (UniqueConstraint("cell_id", "event_id", name="uq_service_events_cell_event"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    cell_id: Mapped[str] = mapped_column(String(40), index=True)
    event_id: Mapped[str] = mapped_column(String(128))
    version: Mapped[int] = mapped_column(Integer)
    """The cell's version after the event."""
    request: Mapped[dict] = mapped_column(JSON)
    answer: Mapped[dict] = mapped_column(JSON)
    created_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True))


class DuplicateEvent(RuntimeError):
    """The cell has an event with this ``event_id`` already; nothing was written."""


@dataclass(frozen=True)
class CellRecord:
    """A cell of the service: its public id, its live session's key, its key's hash, held or not."""

    cell_id: str
    live_key: str
    key_sha256: str
    held: bool
    created_at: dt.datetime
    status: str
    version: int


LIVE_KEY_BYTES = 24
"""Random bytes of a live session's key (32 URL-safe characters)."""


def new_live_key() -> str:
    return secrets.token_urlsafe(LIVE_KEY_BYTES)


MODE_LABELS = {"repair": "repair", "rolling": "rolling re-optimisation"}
"""How a live session's dispatcher mode is named in the list of sessions."""


def short_key(key: str) -> str:
    """The first characters of a session key, to name it to people."""
    return str(key)[:8]


@dataclass(frozen=True)
class LiveSummary:
    """A live session as listed: no blobs. ``id`` is its key."""

    id: str
    created_at: dt.datetime
    updated_at: dt.datetime
    run_id: int | None
    product_name: str
    components: int
    events: int
    status: str
    mode: str | None = None
    """The dispatcher's mode (``Dispatcher.to_dict()["mode"]``): None, ``repair`` or ``rolling``."""
    has_agents: bool = False
    """Whether trained agents dispatch (a stored run's or a saved agents file's)."""

    def label(self) -> str:
        if self.mode in MODE_LABELS:
            who = MODE_LABELS[self.mode]
        elif self.run_id is not None:
            who = f"run #{self.run_id}"
        else:
            who = "saved agents" if self.has_agents else "copilot alone"
        return (f"live {short_key(self.id)} {self.product_name} ({who}), started {self.created_at:%Y-%m-%d %H:%M} UTC, "
                f"{self.events} event(s), last {self.updated_at:%H:%M:%S}")


@dataclass(frozen=True)
class LiveRecord:
    """A live session with everything stored for it. ``id`` is its key."""

    id: str
    created_at: dt.datetime
    updated_at: dt.datetime
    clock_start: float
    run_id: int | None
    product_name: str
    product_sha256: str
    product_csv: bytes
    agents: bytes | None
    dispatch: dict
    events: int
    status: str
    version: int


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    """Write-ahead logging: readers never wait behind a writer, and a process killed mid-write leaves
    the file consistent (the unfinished transaction is simply not there). ``synchronous`` stays FULL,
    so a committed run survives a power cut too. In-memory databases keep their own journal."""
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=FULL")
    finally:
        cursor.close()


def _now() -> dt.datetime:
    return dt.datetime.now(dt.timezone.utc)


class RunStore:
    """The run history in the database at ``url`` (created if missing)."""

    def __init__(self, url: str | None = None):
        self.url = url or database_url()
        kwargs = {}
        sqlite = make_url(self.url).get_backend_name() == "sqlite"
        if sqlite:
            # the training threads write, the pages read: allow both
            kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30}
        self.engine = create_engine(self.url, **kwargs)
        if sqlite:
            event.listen(self.engine, "connect", _sqlite_pragmas)
        Base.metadata.create_all(self.engine)
        self._add_live_keys()

    def _add_live_keys(self) -> None:
        """A database from before session keys: add the column and give every session a key."""
        columns = {c["name"] for c in inspect(self.engine).get_columns(LiveSessionRow.__tablename__)}
        with self.engine.begin() as conn:
            if "key" not in columns:
                conn.execute(text("ALTER TABLE live_sessions ADD COLUMN key VARCHAR(64)"))
                conn.execute(text("CREATE UNIQUE INDEX IF NOT EXISTS ix_live_sessions_key ON live_sessions (key)"))
            ids = conn.execute(select(LiveSessionRow.id).where(LiveSessionRow.key.is_(None))).scalars().all()
            for row_id in ids:
                conn.execute(update(LiveSessionRow).where(LiveSessionRow.id == row_id).values(key=new_live_key()))

    def close(self) -> None:
        self.engine.dispose()

    def add_run(self, *, product_name: str, product_csv: bytes, cell_settings: dict,
                training_settings: dict, plan_json: str, kpis: dict, agents: bytes | None = None,
                comparisons: dict | None = None, stopped: bool = False, wall_seconds: float = 0.0,
                components: int | None = None) -> int:
        """Store one finished run and commit; returns its id."""
        if components is None:
            components = int(json.loads(plan_json)["product"]["components"])
        row = RunRow(created_at=dt.datetime.now(dt.timezone.utc), product_name=product_name[:200],
                     product_sha256=_sha(product_csv), components=components, product_csv=product_csv,
                     cell_settings=cell_settings, training_settings=training_settings, plan_json=plan_json,
                     kpis=kpis, comparisons=comparisons or {}, agents=agents, stopped=stopped,
                     wall_seconds=wall_seconds)
        with Session(self.engine) as session, session.begin():
            session.add(row)
            session.flush()
            return row.id

    def list_runs(self, limit: int = 500) -> list[RunSummary]:
        """The runs, newest first, without their blobs."""
        cols = (RunRow.id, RunRow.created_at, RunRow.product_name, RunRow.components,
                RunRow.cell_settings, RunRow.training_settings, RunRow.kpis, RunRow.stopped,
                RunRow.wall_seconds)
        with Session(self.engine) as session:
            rows = session.execute(select(*cols).order_by(RunRow.id.desc()).limit(limit)).all()
        return [RunSummary(id=r.id, created_at=_aware(r.created_at), product_name=r.product_name,
                           components=r.components, weights=(r.cell_settings or {}).get("weights", {}),
                           skill=(r.cell_settings or {}).get("skill", ""),
                           episodes=int((r.training_settings or {}).get("episodes", 0)), kpis=r.kpis or {},
                           stopped=bool(r.stopped), wall_seconds=float(r.wall_seconds or 0.0))
                for r in rows]

    def get_run(self, run_id: int) -> RunRecord | None:
        with Session(self.engine) as session:
            r = session.get(RunRow, int(run_id))
            if r is None:
                return None
            return RunRecord(id=r.id, created_at=_aware(r.created_at), product_name=r.product_name,
                             product_sha256=r.product_sha256, product_csv=r.product_csv,
                             cell_settings=r.cell_settings, training_settings=r.training_settings,
                             plan_json=r.plan_json, kpis=r.kpis, comparisons=r.comparisons or {},
                             agents=r.agents, stopped=bool(r.stopped), wall_seconds=float(r.wall_seconds or 0.0))

    def delete_run(self, run_id: int) -> bool:
        """Delete one run; False when there was none with that id."""
        with Session(self.engine) as session, session.begin():
            res = session.execute(delete(RunRow).where(RunRow.id == int(run_id)))
            return res.rowcount > 0

    def count(self) -> int:
        with Session(self.engine) as session:
            return int(session.execute(select(func.count(RunRow.id))).scalar_one())

    # ---------------------------------------------------------------- live sessions
    def add_live(self, *, product_name: str, product_csv: bytes, dispatch: dict, clock_start: float,
                 components: int, run_id: int | None = None, agents: bytes | None = None,
                 status: str = LIVE_OPEN, cell: dict | None = None) -> str:
        """Store a new live session (version 1) and commit; returns its key.

        ``cell``: ``{"cell_id": ..., "key_sha256": ...}`` makes it a cell of the service, in the same
        transaction."""
        now = _now()
        row = LiveSessionRow(key=new_live_key(), created_at=now, updated_at=now, clock_start=float(clock_start),
                             run_id=run_id,
                             product_name=product_name[:200], product_sha256=_sha(product_csv),
                             components=int(components), product_csv=product_csv, agents=agents,
                             dispatch=dispatch, events=len(dispatch.get("events", [])), status=status, version=1)
        with Session(self.engine) as session, session.begin():
            session.add(row)
            session.flush()
            if cell is not None:
                session.add(ServiceCellRow(cell_id=str(cell["cell_id"]), live_key=row.key,
                                           key_sha256=str(cell["key_sha256"]), created_at=now, held=False))
            return row.key

    def save_live(self, live_id: str, dispatch: dict, expected_version: int, status: str = LIVE_OPEN,
                  event: dict | None = None) -> int:
        """Write a session's new state if it is still at ``expected_version``; returns the new version.

        Raises :class:`LiveConflict` (nothing written) when the row is gone, was changed since, or
        is no longer open. ``event``: a service event's row (``cell_id``, ``event_id``, ``request``,
        ``answer``), written in the same transaction; :class:`DuplicateEvent` (nothing written) when
        the cell has that ``event_id`` already.
        """
        values = {"k": str(live_id), "expected": int(expected_version), "dispatch": dispatch,
                  "events": len(dispatch.get("events", [])), "status": status, "updated_at": _now(),
                  "version": int(expected_version) + 1}
        try:
            with self.engine.begin() as conn:      # Core, one transaction: the service's hot path
                if conn.execute(_SAVE_LIVE, values).rowcount != 1:
                    raise LiveConflict(f"live session {short_key(live_id)} was changed or closed elsewhere")
                if event is not None:
                    conn.execute(_ADD_EVENT, _event_values(event, int(expected_version) + 1))
        except IntegrityError:
            raise DuplicateEvent(f"event {str(event.get('event_id'))[:40]!r} is stored already") from None
        return int(expected_version) + 1

    # ---------------------------------------------------------------- the cell service's tables
    def add_cell_event(self, event: dict, version: int) -> None:
        """Log an accepted event that changed nothing (the cell stays at ``version``)."""
        try:
            with self.engine.begin() as conn:
                conn.execute(_ADD_EVENT, _event_values(event, int(version)))
        except IntegrityError:
            raise DuplicateEvent(f"event {str(event.get('event_id'))[:40]!r} is stored already") from None

    def get_cell_event(self, cell_id: str, event_id: str) -> dict | None:
        """A stored event: ``{"version", "request", "answer"}``, or None."""
        with self.engine.connect() as conn:
            r = conn.execute(_GET_EVENT, {"cell_id": str(cell_id), "event_id": str(event_id)}).first()
        return None if r is None else {"version": int(r.version), "request": r.request, "answer": r.answer}

    def cell_event_and_cell(self, cell_id: str, event_id: str) -> tuple[dict | None, CellRecord | None]:
        """:meth:`get_cell_event` and :meth:`get_cell` on one connection (the service's check before an event)."""
        with self.engine.connect() as conn:
            e = conn.execute(_GET_EVENT, {"cell_id": str(cell_id), "event_id": str(event_id)}).first()
            r = conn.execute(_GET_CELL, {"cell_id": str(cell_id)}).first()
        event = None if e is None else {"version": int(e.version), "request": e.request, "answer": e.answer}
        return event, (None if r is None else _cell_of(r))

    def cell_events(self, cell_id: str) -> list[dict]:
        """A cell's stored event log, in the order accepted: ``event_id``, ``version``, ``request``, ``answer``."""
        with Session(self.engine) as session:
            rows = session.execute(select(ServiceEventRow).where(ServiceEventRow.cell_id == str(cell_id))
                                   .order_by(ServiceEventRow.id)).scalars().all()
            return [{"event_id": r.event_id, "version": int(r.version), "request": r.request, "answer": r.answer}
                    for r in rows]

    def get_cell(self, cell_id: str) -> CellRecord | None:
        """The service's cell ``cell_id`` with its session's status and version (None if there is none)."""
        with self.engine.connect() as conn:
            r = conn.execute(_GET_CELL, {"cell_id": str(cell_id)}).first()
        return None if r is None else _cell_of(r)

    def list_cells(self, status: str | None = LIVE_OPEN) -> list[CellRecord]:
        """The service's cells whose session has ``status`` (None: all), oldest first."""
        q = (select(ServiceCellRow, LiveSessionRow.status, LiveSessionRow.version)
             .join(LiveSessionRow, LiveSessionRow.key == ServiceCellRow.live_key)
             .order_by(ServiceCellRow.created_at, ServiceCellRow.cell_id))
        if status is not None:
            q = q.where(LiveSessionRow.status == status)
        with Session(self.engine) as session:
            return [_cell_record(*r) for r in session.execute(q).all()]

    def cell_versions(self) -> dict[str, tuple[int, bool]]:
        """Every service cell's session version and whether it is held: one query, for a poll."""
        with self.engine.connect() as conn:
            return {r.cell_id: (int(r.version), bool(r.held)) for r in conn.execute(_CELL_VERSIONS)}

    def set_cell_held(self, cell_id: str, held: bool, expected_version: int) -> int:
        """Hold or unhold a cell whose session is open and at ``expected_version``; returns the new
        version (the session's row counts it). :class:`LiveConflict` when it is not."""
        with Session(self.engine) as session, session.begin():
            cell = session.get(ServiceCellRow, str(cell_id))
            if cell is None:
                raise LiveConflict(f"there is no cell {str(cell_id)[:40]!r}")
            stmt = (update(LiveSessionRow)
                    .where(LiveSessionRow.key == cell.live_key, LiveSessionRow.version == int(expected_version),
                           LiveSessionRow.status == LIVE_OPEN)
                    .values(updated_at=_now(), version=int(expected_version) + 1))
            if session.execute(stmt).rowcount != 1:
                raise LiveConflict(f"cell {str(cell_id)[:40]!r} was changed or closed elsewhere")
            cell.held = bool(held)
        return int(expected_version) + 1

    def close_live(self, live_id: str) -> bool:
        """Mark an open session closed (it is kept, no longer listed as open); False if it was not open."""
        stmt = (update(LiveSessionRow).where(LiveSessionRow.key == str(live_id), LiveSessionRow.status == LIVE_OPEN)
                .values(status=LIVE_CLOSED, updated_at=_now(), version=LiveSessionRow.version + 1))
        with Session(self.engine) as session, session.begin():
            return session.execute(stmt).rowcount == 1

    def get_live(self, live_id: str) -> LiveRecord | None:
        """The session with key ``live_id`` (None if there is none)."""
        with Session(self.engine) as session:
            r = session.execute(select(LiveSessionRow).where(LiveSessionRow.key == str(live_id))).scalar()
            if r is None:
                return None
            return LiveRecord(id=r.key, created_at=_aware(r.created_at), updated_at=_aware(r.updated_at),
                              clock_start=float(r.clock_start), run_id=r.run_id, product_name=r.product_name,
                              product_sha256=r.product_sha256, product_csv=r.product_csv, agents=r.agents,
                              dispatch=r.dispatch, events=int(r.events), status=r.status, version=int(r.version))

    def live_version(self, live_id: str) -> int | None:
        """The stored version of a session (a cheap check whether another window changed it)."""
        with self.engine.connect() as conn:
            v = conn.execute(_LIVE_VERSION, {"k": str(live_id)}).scalar()
        return None if v is None else int(v)

    def list_live(self, status: str | None = LIVE_OPEN, limit: int = 200,
                  keys: list[str] | None = None) -> list[LiveSummary]:
        """Live sessions, most recently updated first (only ``status`` ones; None for all; only those
        with one of ``keys`` when given)."""
        cols = (LiveSessionRow.key, LiveSessionRow.created_at, LiveSessionRow.updated_at, LiveSessionRow.run_id,
                LiveSessionRow.product_name, LiveSessionRow.components, LiveSessionRow.events,
                LiveSessionRow.status, func.json_extract(LiveSessionRow.dispatch, "$.mode"),
                LiveSessionRow.agents.is_not(None))
        q = select(*cols).order_by(LiveSessionRow.updated_at.desc(), LiveSessionRow.id.desc()).limit(limit)
        if status is not None:
            q = q.where(LiveSessionRow.status == status)
        if keys is not None:
            q = q.where(LiveSessionRow.key.in_([str(k) for k in keys]))
        with Session(self.engine) as session:
            rows = session.execute(q).all()
        return [LiveSummary(id=r.key, created_at=_aware(r.created_at), updated_at=_aware(r.updated_at),
                            run_id=r.run_id, product_name=r.product_name, components=r.components,
                            events=int(r.events), status=r.status, mode=r[8], has_agents=bool(r[9]))
                for r in rows]


# The cell service's hot path, built once (SQLAlchemy Core with bound parameters: no ORM objects and
# no statement built per event).
_LIVES, _CELLS, _EVENTS = LiveSessionRow.__table__, ServiceCellRow.__table__, ServiceEventRow.__table__
_SAVE_LIVE = (update(_LIVES)
              .where(_LIVES.c.key == bindparam("k"), _LIVES.c.version == bindparam("expected"),
                     _LIVES.c.status == LIVE_OPEN)
              .values(dispatch=bindparam("dispatch"), events=bindparam("events"), status=bindparam("status"),
                      updated_at=bindparam("updated_at"), version=bindparam("version")))
_ADD_EVENT = insert(_EVENTS)
_GET_EVENT = (select(_EVENTS.c.version, _EVENTS.c.request, _EVENTS.c.answer)
              .where(_EVENTS.c.cell_id == bindparam("cell_id"), _EVENTS.c.event_id == bindparam("event_id")))
_GET_CELL = (select(_CELLS.c.cell_id, _CELLS.c.live_key, _CELLS.c.key_sha256, _CELLS.c.held, _CELLS.c.created_at,
                    _LIVES.c.status, _LIVES.c.version)
             .join(_LIVES, _LIVES.c.key == _CELLS.c.live_key).where(_CELLS.c.cell_id == bindparam("cell_id")))
_LIVE_VERSION = select(_LIVES.c.version).where(_LIVES.c.key == bindparam("k"))
_CELL_VERSIONS = (select(_CELLS.c.cell_id, _LIVES.c.version, _CELLS.c.held)
                  .join(_LIVES, _LIVES.c.key == _CELLS.c.live_key))


def _cell_of(r) -> CellRecord:
    """A :data:`_GET_CELL` row as a record."""
    return CellRecord(cell_id=r.cell_id, live_key=r.live_key, key_sha256=r.key_sha256, held=bool(r.held),
                      created_at=_aware(r.created_at), status=r.status, version=int(r.version))


def _event_values(event: dict, version: int) -> dict:
    """A service event's row as column values (written with Core: no ORM object for the hot path)."""
    return {"cell_id": str(event["cell_id"]), "event_id": str(event["event_id"]), "version": int(version),
            "request": event["request"], "answer": event["answer"], "created_at": _now()}


def _cell_record(row: ServiceCellRow, status: str, version: int) -> CellRecord:
    return CellRecord(cell_id=row.cell_id, live_key=row.live_key, key_sha256=row.key_sha256, held=bool(row.held),
                      created_at=_aware(row.created_at), status=status, version=int(version))


def _aware(t: dt.datetime) -> dt.datetime:
    """SQLite returns naive datetimes; they were written in UTC."""
    return t if t.tzinfo is not None else t.replace(tzinfo=dt.timezone.utc)


_STORES: dict[str, RunStore] = {}
_STORES_LOCK = threading.Lock()


def open_store(url: str | None = None) -> RunStore:
    """One shared :class:`RunStore` per URL in this process (the engine pools connections)."""
    url = url or database_url()
    with _STORES_LOCK:
        store = _STORES.get(url)
        if store is None:
            store = _STORES[url] = RunStore(url)
        return store
