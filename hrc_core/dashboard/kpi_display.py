"""KPIs shown to people: one card per KPI (:class:`KpiCard`, :func:`kpi_cards`) laid out in rows
(:func:`card_rows`), and a side-by-side table of several plans' KPIs (:func:`kpi_table`)."""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from . import kpi_info


@dataclass(frozen=True)
class KpiCard:
    key: str
    label: str
    value: str
    """The value with its unit."""
    delta: str | None
    """Against the reference plan (the copilot alone), or None."""
    delta_color: str
    """``normal`` when more is better, ``inverse`` when less is better (Streamlit's convention)."""
    help: str = ""


def _fmt(v) -> str:
    return kpi_info.number(v)


CARDS_PER_ROW = 4
"""KPI cards in a row: four fit a label such as ``Person idle (time units)`` and an eight-character value at
1400 px (the browser test reads every page at that width and fails on a cut card)."""


def kpi_cards(kpis: dict, reference: dict | None = None, seconds: bool = False) -> list[KpiCard]:
    """One card per KPI the plan has, in display order; the delta is against ``reference`` when given.

    ``seconds``: the product gives times, so time KPIs are in seconds (else in time units). The unit is in
    the label (``Makespan (s)``), the value is the figure alone (:func:`kpi_info.number`), so that a card of
    a row of :data:`CARDS_PER_ROW` never cuts it.
    """
    cards = []
    for key in kpi_info.keys_of(kpis):
        k = kpi_info.info(key)
        delta = None
        if reference is not None and key in reference:
            d = float(kpis[key]) - float(reference[key])
            delta = ("+" if d > 0 else "") + _fmt(round(d, 2)) if d else "0"
        unit = kpi_info.unit_text(k, seconds)
        help_text = (f"**{k.label}.** " if k.short else "") + k.help + (f" In {unit}." if unit else "")
        cards.append(KpiCard(key, kpi_info.card_label(k, seconds), _fmt(kpis[key]), delta,
                             "normal" if k.better > 0 else "inverse" if k.better < 0 else "off", help_text))
    return cards


def card_rows(cards: list, per_row: int = CARDS_PER_ROW) -> list[list]:
    """The cards in rows of ``per_row`` (the pages draw one ``st.columns(per_row)`` per row)."""
    return [cards[i:i + per_row] for i in range(0, len(cards), per_row)]


def kpi_table(kpis_by_plan: dict[str, dict], seconds: bool = False, rewards: bool = True) -> pd.DataFrame:
    """KPIs as rows, one column per plan (for a side-by-side table), with the unit and which way is better.

    ``rewards=False`` leaves out the KPIs that depend on the importances (runs of other importances).
    """
    rows = []
    for key in kpi_info.keys_of(*kpis_by_plan.values()):
        if not rewards and key in kpi_info.REWARD_KEYS:
            continue
        k = kpi_info.info(key)
        row = {"KPI": k.label, "unit": kpi_info.unit_text(k, seconds),
               "better": "higher" if k.better > 0 else "lower" if k.better < 0 else ""}
        for name, kpis in kpis_by_plan.items():
            v = kpis.get(key) if kpis else None
            row[name] = _fmt(v) if v is not None else "–"
        rows.append(row)
    return pd.DataFrame(rows)
