"""Results a process engineer reads, in a real browser at 1400 px (issue 25): ids on the Gantt's bars, a task
list per operator beside it, the Compared table whole, seconds where the product has seconds, and no jargon.

Uses the server and chromium fixtures of test_browser.py (skipped with the reason when chromium is missing).
"""
from __future__ import annotations

import re

import pytest

from conftest import DATA

pytestmark = pytest.mark.browser
tb = pytest.importorskip("test_browser", reason="the browser fixtures are not available")
server, browser = tb.server, tb.browser          # the module-scoped fixtures, as fixtures of this module

JARGON = [r"ε", r"§", r"\brule \d", r"\brl\b", r"\bp95\b", r"benchmarks/", r"alphas?\b", r"Q-value",
          r"hrc-plan/1", r"\b1 tasks\b", r"\b1 attempts\b"]
"""Words the issue found on screen that a process engineer should not have to read."""

GANTT_BARS = """() => Array.from(document.querySelectorAll('.js-plotly-plot')).filter(d => d.closest(
        '[class*="st-key-gantt-"]')).slice(0, 1).map(d => {
    const traces = [...d.querySelectorAll('.trace.bars')];
    const tasks = d.data.filter(t => t.type === 'bar').map((t, i) => [t, traces[i]]).filter(([t]) => t.name !== 'idle');
    const bars = tasks.flatMap(([, el]) => [...el.querySelectorAll('.point')]);
    const labelled = bars.filter(b => { const t = b.querySelector('text'); return t && t.textContent.trim(); });
    return {bars: bars.length, labelled: labelled.length};
})[0]"""
"""The first Gantt's task bars (not the idle gaps) and how many carry their component's id."""

TABLE_SCROLLS = """frame => { const s = frame.querySelector('.dvn-scroller');
    return s ? {scroll: s.scrollWidth, client: s.clientWidth} : null; }"""
"""A data frame's grid: how wide its content is against its box (wider: it scrolls sideways)."""


def _jargon(text: str) -> list[str]:
    return [p for p in JARGON if re.search(p, text)]


def test_a_plan_in_seconds_reads_without_a_manual(server, browser):
    page = tb.open_page(browser, server)
    tb.upload(page, DATA / "template.csv")
    page.get_by_text("is valid").first.wait_for(timeout=15_000)
    tb.prepare(page, episodes=5)
    page.get_by_role("button", name="Train and plan").click()
    tb.wait_result(page)
    page.wait_for_timeout(1500)                   # plotly lays out its figures after the script ends
    bars = page.evaluate(GANTT_BARS)
    assert bars is not None and bars["bars"] > 0
    assert bars["labelled"] == bars["bars"], f"{bars['labelled']} of {bars['bars']} bars carry their id"
    for who in ("Person", "Cobot"):                 # each operator's tasks in order, beside the Gantt
        assert page.get_by_text(re.compile(rf"^{who}: \d+ tasks?$")).count() >= 1, who
    compared = page.locator('xpath=//h3[normalize-space()="Compared"]/following::*[@data-testid="stDataFrame"][1]')
    table = compared.evaluate(TABLE_SCROLLS)
    assert table is not None and table["scroll"] <= table["client"] + 1, f"the Compared table scrolls: {table}"
    body = page.inner_text("body")
    assert "time units" not in body and " s" in body
    assert _jargon(body) == [], _jargon(body)
    for name in ("History", "Live cell", "Ergonomics"):
        tb.go(page, name)
        assert _jargon(page.inner_text("body")) == [], (name, _jargon(page.inner_text("body")))
    page.close()


def test_an_address_without_its_session_says_how_to_come_back(server, browser):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.goto(f"{server}/Plan")                                   # no ?s=: a new session, and the page says why
    page.get_by_text("A new session: your work").wait_for(timeout=30_000)
    assert "?s=" in page.url
    page.goto(f"{server}/Plan?s={'Q' * 32}")                       # a key this server does not know
    page.get_by_text("The session of this address was not found").wait_for(timeout=30_000)
    assert "the History page keeps every finished run" in page.inner_text("body")
    page.close()
