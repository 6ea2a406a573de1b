"""The run history: every finished run, kept in a database through SQLAlchemy 2.

One row per run holds everything needed to reopen it: the product's CSV
bytes, the settings, the plan (``hrc-plan/1`` JSON), its KPIs, the KPIs of the
plans it was compared with, and the trained agents. Each run is written in
one transaction, committed at once, so a crash or a killed server later loses
no finished run.

The database is named by a URL: ``HRC_DATABASE_URL`` in the environment, or
``sqlite:///runs.sqlite`` (a file in the working directory). PostgreSQL is a
URL away (``postgresql+psycopg://user:pass@host/db``, with its driver
installed). Nothing here knows Streamlit.
"""
from __future__ import annotations

import datetime as dt
import hashlib
import json
import os
import threading
from dataclasses import dataclass

from sqlalchemy import (JSON, Boolean, DateTime, Float, Integer, LargeBinary, String, Text, create_engine, delete,
                        func, select)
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


class RunStore:
    """The run history in the database at ``url`` (created if missing)."""

    def __init__(self, url: str | None = None):
        self.url = url or database_url()
        kwargs = {}
        if make_url(self.url).get_backend_name() == "sqlite":
            # the training threads write, the pages read: allow both
            kwargs["connect_args"] = {"check_same_thread": False, "timeout": 30}
        self.engine = create_engine(self.url, **kwargs)
        Base.metadata.create_all(self.engine)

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
