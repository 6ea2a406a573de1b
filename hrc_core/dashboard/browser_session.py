"""A browser's work kept on the server, so that a reload (F5) loses nothing.

Each browser session gets an unguessable key (``secrets.token_urlsafe``) in
its URL (``?s=KEY``). Its working product (the opened file, the draft with
the user's edits, the last valid version), the Plan page's inputs and its
latest result are written to the run database (table ``browser_sessions``)
whenever they change; a page opened with a known key restores them, and
finds the training job of that key if one still runs (:mod:`hrc_core.dashboard.job_registry`).

Rows are kept for ``HRC_SESSION_DAYS`` days after their last change (default 30) and at most
:data:`MAX_SESSIONS` of them, the least recently changed dropped first (issue 26: they were never
pruned); a new browser session prunes at most once an hour per server (:func:`prune`).

Anyone with the URL has the work: the key is as private as the link.
Only JSON and the trained agents' bytes are stored (nothing is unpickled).
The pages pass Streamlit's ``session_state`` and ``query_params`` in as plain
mappings; nothing here imports Streamlit.
"""
from __future__ import annotations

import datetime as dt
import hashlib
import json
import logging
import re
import secrets
from typing import MutableMapping

import os
import time

from sqlalchemy import JSON, DateTime, LargeBinary, String, delete, func, select
from sqlalchemy.orm import Mapped, Session, mapped_column

from .app_state import AppState, ProductSlot, table_from_csv
from .jobs import _b64, _unb64, restore_run_result, run_result_doc
from ..product import ProductError, parse_product
from ..store import Base, open_store

log = logging.getLogger(__name__)

QUERY_KEY = "s"
"""The URL's query parameter that holds the browser's key."""
STATE, KEY, SAVED = "hrc", "hrc_key", "hrc_saved"
"""Where the pages' session state keeps the AppState, the key and what was last written."""
FRESH = "hrc_fresh"
"""Set when this browser session started afresh: ``new`` (the URL had no key) or ``unknown`` (its key opened
nothing: another server's, a mistyped or a deleted one), for the page to say how work is found again."""
_KEY_RE = re.compile(r"^[A-Za-z0-9_-]{16,64}$")


class BrowserSessionRow(Base):
    __tablename__ = "browser_sessions"

    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    updated_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True), index=True)
    work: Mapped[dict] = mapped_column(JSON)
    """The product slot and the Plan page's inputs (:func:`work_doc`)."""
    result: Mapped[dict | None] = mapped_column(JSON, nullable=True)
    """The latest result (:func:`run_result_doc`), or None."""
    agents: Mapped[bytes | None] = mapped_column(LargeBinary, nullable=True)


def new_key() -> str:
    return secrets.token_urlsafe(24)


DAYS_ENV = "HRC_SESSION_DAYS"
DEFAULT_DAYS = 30.0
MAX_SESSIONS = 10_000
"""Browser sessions kept at most (each holds a product, its draft and maybe a result with its agents)."""
PRUNE_EVERY = 3600.0
_PRUNED: dict[str, float] = {}


def keep_days() -> float:
    raw = os.environ.get(DAYS_ENV, "").strip()
    try:
        return max(0.0, float(raw)) if raw else DEFAULT_DAYS
    except ValueError:
        return DEFAULT_DAYS


def prune(store, now: dt.datetime | None = None, days: float | None = None, max_sessions: int = MAX_SESSIONS) -> int:
    """Delete the browser sessions unchanged for ``days`` (default :func:`keep_days`) and the least recently
    changed beyond ``max_sessions``; returns how many went."""
    now = now or dt.datetime.now(dt.timezone.utc)
    cutoff = now - dt.timedelta(days=keep_days() if days is None else days)
    with Session(_engine(store)) as session, session.begin():
        gone = session.execute(delete(BrowserSessionRow).where(BrowserSessionRow.updated_at < cutoff)).rowcount or 0
        count = session.scalar(select(func.count()).select_from(BrowserSessionRow)) or 0
        if count > max_sessions:
            oldest = (select(BrowserSessionRow.key).order_by(BrowserSessionRow.updated_at, BrowserSessionRow.key)
                      .limit(count - max_sessions).scalar_subquery())
            gone += session.execute(delete(BrowserSessionRow).where(BrowserSessionRow.key.in_(oldest))).rowcount or 0
    return gone




# ---------------------------------------------------------------- documents
def work_doc(state: AppState) -> dict:
    """What a reload must find again of the product and the inputs (JSON)."""
    s = state.product
    return {"data": _b64(s.data), "name": s.product.name if s.product is not None else s.base_name,
            "source": s.source, "base_data": _b64(s.base_data), "base_name": s.base_name,
            "base_source": s.base_source, "draft_data": _b64(s.draft_data), "inputs": dict(state.inputs),
            "tradeoff": dict(state.tradeoff) if state.tradeoff else None}


def restore_work(state: AppState, doc: dict) -> None:
    """Put a :func:`work_doc` back into ``state`` (raises ProductError/KeyError when it is damaged)."""
    data, base, draft = _unb64(doc["data"]), _unb64(doc["base_data"]), _unb64(doc["draft_data"])
    slot = ProductSlot()
    slot.product, slot.data, slot.source = parse_product(data, doc["name"]), data, doc["source"]
    slot._set_base(table_from_csv(base), base, doc["base_name"], doc["base_source"])
    slot.draft_data = draft
    try:
        parse_product(draft, doc["base_name"])
    except ProductError as exc:
        slot.draft_problems = exc.problems
    slot.restart_editor()
    state.product = slot
    inputs = dict(state.inputs)
    inputs.update({k: v for k, v in (doc.get("inputs") or {}).items() if k in inputs})
    state.inputs = inputs
    tradeoff = doc.get("tradeoff")
    if isinstance(tradeoff, dict) and all(isinstance(tradeoff.get(k), str) for k in ("study", "row")):
        state.tradeoff = {"study": tradeoff["study"], "row": tradeoff["row"]}


# ---------------------------------------------------------------- the table
_CREATED: set[str] = set()


def _engine(store):
    if store.url not in _CREATED:
        BrowserSessionRow.__table__.create(store.engine, checkfirst=True)
        _CREATED.add(store.url)
    return store.engine


def save(store, key: str, work: dict | None = None, result: dict | None = None,
         agents: bytes | None = None, with_result: bool = False) -> None:
    """Write the work and/or (``with_result``) the result of ``key`` (one committed transaction)."""
    now = dt.datetime.now(dt.timezone.utc)
    with Session(_engine(store)) as session, session.begin():
        row = session.get(BrowserSessionRow, key)
        created = row is None
        if row is None:
            row = BrowserSessionRow(key=key, updated_at=now, work=work or {}, result=None, agents=None)
            session.add(row)
        if work is not None:
            row.work = work
        if with_result:
            row.result, row.agents = result, agents
        row.updated_at = now
    if created and time.monotonic() - _PRUNED.get(store.url, -PRUNE_EVERY) >= PRUNE_EVERY:
        _PRUNED[store.url] = time.monotonic()
        try:
            prune(store)
        except Exception:  # noqa: BLE001 - pruning must never lose the work just saved
            log.exception("pruning old browser sessions failed")


def load(store, key: str) -> tuple[dict, dict | None, bytes | None] | None:
    with Session(_engine(store)) as session:
        r = session.execute(select(BrowserSessionRow.work, BrowserSessionRow.result, BrowserSessionRow.agents)
                            .where(BrowserSessionRow.key == key)).first()
    return None if r is None else (r.work, r.result, r.agents)


# ---------------------------------------------------------------- the pages' side
def _digest(doc) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def attach(session_state: MutableMapping, query_params: MutableMapping, session_id: str | None = None,
           store_factory=open_store) -> AppState:
    """This browser session's AppState: the one in memory, else the stored one of the URL's key, else new.

    Puts the key in the URL (a page change drops it) and finds the key's
    running training job, if any.
    """
    from .job_registry import registry

    state = session_state.get(STATE)
    if state is None:
        key = query_params.get(QUERY_KEY)
        state = restored = None
        if isinstance(key, str) and _KEY_RE.match(key):
            state = restored = _restore(key, store_factory)
        if state is None:
            session_state[FRESH] = "unknown" if key else "new"
            key = new_key()
            state = AppState.new()
        session_state[STATE], session_state[KEY] = state, key
        session_state[SAVED] = (None, None) if restored is None else (_digest(work_doc(state)), id(state.result))
        if state.job is None:
            state.job = registry().find(key, session_id)
    key = session_state.get(KEY)
    if key is None:  # a state made elsewhere (tests): give it a key
        key = session_state[KEY] = new_key()
    if query_params.get(QUERY_KEY) != key:
        query_params[QUERY_KEY] = key
    return state


def _restore(key: str, store_factory) -> AppState | None:
    try:
        found = load(store_factory(), key)
    except Exception:  # noqa: BLE001 - no database: a fresh session, not a traceback
        log.exception("restoring browser session failed")
        return None
    if found is None:
        return None
    work, result, agents = found
    state = AppState.new()
    try:
        restore_work(state, work)
    except Exception:  # noqa: BLE001 - a damaged row gives a fresh session
        log.exception("stored work of a browser session could not be restored")
        return None
    if result:
        try:
            state.result = restore_run_result(result, agents)
        except Exception:  # noqa: BLE001
            log.exception("stored result of a browser session could not be restored")
    return state


def persist(session_state: MutableMapping, store_factory=open_store) -> str | None:
    """Write what changed since the last write; returns why it could not be written, or None."""
    state, key = session_state.get(STATE), session_state.get(KEY)
    if state is None or key is None:
        return None
    work = work_doc(state)
    digest, result_id = session_state.get(SAVED, (None, None))
    new_digest = _digest(work)
    result_changed = id(state.result) != result_id
    if new_digest == digest and not result_changed:
        return None
    try:
        kwargs = {}
        if result_changed:
            o = state.result
            kwargs = dict(with_result=True, result=run_result_doc(o) if o is not None else None,
                          agents=o.agents if o is not None else None)
        save(store_factory(), key, work, **kwargs)
    except Exception as exc:  # noqa: BLE001 - the work stays in memory; say so
        log.exception("saving browser session failed")
        return f"your work could not be saved on the server (a reload would lose it): {exc}"
    session_state[SAVED] = (new_digest, id(state.result))
    return None
