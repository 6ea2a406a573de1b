"""Stored runs on the History page: a run reopened (:func:`reopen_run`) and the runs listed.

What each run's details are beyond its summary (:func:`run_details`: the study that made it, the episodes it
played), the pickers' labels, the groups by study, the filter and the table of runs (:func:`run_rows`).
"""
from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

import pandas as pd

from . import kpi_info
from .jobs import COPILOT, LEARNED, OPTIMUM
from ..plan import Plan
from ..product import Product, parse_product


@dataclass
class ReopenedRun:
    """A stored run made usable again: its product, its plan, the KPIs it was compared with."""

    id: int
    label: str
    product: Product
    plan: Plan
    kpis_by_plan: dict[str, dict]
    exact_message: str
    agents: bytes | None
    product_csv: bytes


def reopen_run(record, label: str = "") -> ReopenedRun:
    """Rebuild a run stored by :mod:`hrc_core.store` (a ``RunRecord``)."""

    product = parse_product(record.product_csv, record.product_name)
    plan = Plan.from_json(record.plan_json)
    comp = record.comparisons or {}
    exact = comp.get("exact") or {}
    kpis = {}
    if exact.get("kpis"):
        kpis[OPTIMUM] = exact["kpis"]
    if comp.get("learned") or "method" not in comp:     # a run stored before the planning path: its plan is learned
        kpis[LEARNED] = comp.get("learned") or plan.kpis
    if comp.get("copilot"):
        kpis[COPILOT] = comp["copilot"]
    return ReopenedRun(record.id, label or f"run #{record.id}", product, plan, kpis,
                       exact.get("message", "not recorded"), record.agents, record.product_csv)


def same_importances(a: Plan, b: Plan) -> bool:
    """Whether two plans were made with the same pillar importances (so their rewards compare)."""
    wa, wb = (a.settings or {}).get("weights", {}), (b.settings or {}).get("weights", {})
    return ({k: float(v) for k, v in wa.items()} == {k: float(v) for k, v in wb.items()}
            and (a.settings or {}).get("objective") == (b.settings or {}).get("objective"))


@dataclass(frozen=True)
class RunDetail:
    """What the History lists of a run beyond its summary: the study that made it, the episodes it trained,
    its time unit."""

    study: str
    """The study's name (``weights simplex of laptop``), or "" for a run of the Plan page or the CLI."""
    played: int | None
    """Episodes trained (early stopping or Stop may end before the episodes asked for); None: no training."""
    seconds: bool
    """The product gives task times: the run's times are seconds."""


PLAN_PAGE = "the Plan page"
"""The History's group of the runs no study made (the Plan page's, the command line's)."""
_DETAILS: dict[tuple[str, int], RunDetail] = {}


def run_details(store, ids) -> dict[int, RunDetail]:
    """:class:`RunDetail` of each stored run of ``ids``. A run never changes once stored, so each is read
    from the database once per server (its training settings, the plan's training record, the product's
    header) and kept."""
    url = getattr(store, "url", "")
    missing = [int(i) for i in ids if (url, int(i)) not in _DETAILS]
    if missing:
        import json
        from sqlalchemy import select
        from sqlalchemy.orm import Session
        from ..store import RunRow
        with Session(store.engine) as session:
            for k in range(0, len(missing), 200):
                chunk = missing[k:k + 200]
                rows = session.execute(select(RunRow.id, RunRow.training_settings, RunRow.plan_json,
                                              RunRow.product_csv).where(RunRow.id.in_(chunk))).all()
                for r in rows:
                    try:
                        training = json.loads(r.plan_json).get("training") or {}
                    except (TypeError, ValueError):
                        training = {}
                    rewards = training.get("episode_rewards")
                    header = bytes(r.product_csv or b"").split(b"\n", 1)[0].lower()
                    _DETAILS[(url, r.id)] = RunDetail(str((r.training_settings or {}).get("study") or ""),
                                                      len(rewards) if isinstance(rewards, list) else None,
                                                      b"human_time" in header and b"cobot_time" in header)
    return {int(i): _DETAILS.get((url, int(i)), RunDetail("", None, False)) for i in ids}


def episodes_text(asked, played: int | None) -> str:
    """``300``, or ``100 of 300`` for a run that trained fewer than it asked for (early stopping, Stop)."""
    if played is None or asked in (None, "") or int(played) == int(asked):
        return str(asked if played is None else played)
    return f"{played} of {asked}"


def run_label(summary, detail: RunDetail | None = None) -> str:
    """A stored run as the History's pickers name it: ``#12 2026-05-01 10:00 laptop (E50/S50/Env50, medium,
    100 of 300 episodes; weights simplex of laptop)``."""
    d = detail or RunDetail("", None, False)
    w = summary.weights
    return (f"#{summary.id} {summary.created_at:%Y-%m-%d %H:%M} {summary.product_name} "
            f"(E{w.get('economic', '?')}/S{w.get('social', '?')}/Env{w.get('environmental', '?')}, "
            f"{summary.skill}, {episodes_text(summary.episodes, d.played)} episodes"
            + (f"; {d.study}" if d.study else "") + ")")


def run_groups(summaries, details: dict[int, RunDetail]) -> pd.DataFrame:
    """The History's groups: one row per study (and per product in it), then the Plan page's runs; how many
    runs each has and when they were made. The studies first, newest first, then the Plan page's runs."""
    groups: dict[tuple[str, str], list] = {}
    for s in summaries:
        d = details.get(s.id)
        groups.setdefault((d.study if d and d.study else PLAN_PAGE, s.product_name), []).append(s)
    rows = [{"made by": study, "product": product, "runs": len(runs),
             "first": f"{min(r.created_at for r in runs):%Y-%m-%d %H:%M}",
             "last": f"{max(r.created_at for r in runs):%Y-%m-%d %H:%M}"}
            for (study, product), runs in groups.items()]
    rows.sort(key=lambda r: r["last"], reverse=True)                 # newest first,
    rows.sort(key=lambda r: r["made by"] == PLAN_PAGE)                # the studies before the Plan page's runs
    return pd.DataFrame(rows, columns=["made by", "product", "runs", "first", "last"])


def filter_runs(summaries, details: dict[int, RunDetail], group: str | None = None, text: str = "") -> list:
    """The runs of one group (a study's name, :data:`PLAN_PAGE`, or None for all) whose product, study or
    number contains ``text`` (any case)."""
    want = text.strip().casefold()
    out = []
    for s in summaries:
        d = details.get(s.id)
        made_by = d.study if d and d.study else PLAN_PAGE
        if group not in (None, made_by):
            continue
        if want and not any(want in x.casefold() for x in (s.product_name, made_by, f"#{s.id}")):
            continue
        out.append(s)
    return out


def run_rows(summaries, timezone: str | None = None, details: dict[int, RunDetail] | None = None) -> pd.DataFrame:
    """The history as a table (one row per stored run, newest first).

    Times are shown in ``timezone`` (the browser's, an IANA name) when it is
    known, else in UTC; the column says which.
    """
    zone, zone_name = dt.timezone.utc, "UTC"
    if timezone:
        try:
            zone, zone_name = ZoneInfo(timezone), timezone
        except (ZoneInfoNotFoundError, ValueError):
            pass
    when = f"when ({zone_name})"
    details = details or {}
    rows = []
    for s in summaries:
        w = s.weights
        d = details.get(s.id)
        rows.append({"run": s.id, when: f"{s.created_at.astimezone(zone):%Y-%m-%d %H:%M:%S}",
                     "product": s.product_name, "made by": (d.study or PLAN_PAGE) if d else None,
                     "components": s.components,
                     "economic / social / environmental": f"{w.get('economic', '?')} / {w.get('social', '?')} / "
                                                          f"{w.get('environmental', '?')}",
                     "skill": s.skill, "episodes": episodes_text(s.episodes, d.played if d else None),
                     "time unit": kpi_info.time_unit(d.seconds) if d else None,
                     "makespan": s.kpis.get("makespan"),
                     "person idle": s.kpis.get("human_idle"), "cobot idle": s.kpis.get("cobot_idle"),
                     "quality": s.kpis.get("quality"), "person's hazardous": s.kpis.get("human_hazardous"),
                     "reward (own importances)": round(float(s.kpis.get("episode_reward", 0)), 2),
                     "stopped early": "yes" if s.stopped else ""})
    table = pd.DataFrame(rows)
    return table.dropna(axis=1, how="all") if len(table) else table
