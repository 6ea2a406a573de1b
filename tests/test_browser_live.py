"""The Live cell page in a real browser: start, report, reload mid-run (the same state), finish, download.

Uses the server and browser fixtures of test_browser.py (Debian's chromium through Playwright; skipped
with the reason when it is missing).
"""
from __future__ import annotations

import re
import time

import pytest

from conftest import DATA
from hrc_core.plan import Plan, validate_plan
from hrc_core.product import load_product

pytestmark = pytest.mark.browser
tb = pytest.importorskip("test_browser", reason="the browser fixtures are not available")
pages = pytest.importorskip("test_browser_pages", reason="the 1400 px checks are not available")
server, browser = tb.server, tb.browser          # the module-scoped fixtures, as fixtures of this module


def _op_busy(page, operator: str) -> bool:
    return page.locator(f".st-key-live_done_{operator} button").count() > 0


def _click(page, key: str) -> None:
    before = _settled(page)
    page.locator(f".st-key-{key} button").click()
    tb.until(lambda: _visible(page) != before, 20, f"the page to change after {key}")
    tb.wait_idle(page)


def _settled(page, timeout=20.0) -> dict:
    """The visible state once the Gantt is drawn and two reads in a row agree."""
    last = None
    deadline = time.time() + timeout
    while time.time() < deadline:
        now = _visible(page)
        if now["gantt"] is not None and now == last:
            return now
        last = now
        time.sleep(0.25)
    raise AssertionError("the page did not settle")


def _visible(page) -> dict:
    """What the page shows of the session: the Gantt's blocks, each operator's task, the counters."""
    gantt = page.evaluate("""() => {
        const d = Array.from(document.querySelectorAll('.js-plotly-plot'))
            .find(p => ((p.layout && p.layout.title && p.layout.title.text) || '').replace(/<[^>]+>/g, '')
                    .startsWith('So far'));
        if (!d) return null;
        return {title: d.layout.title.text, traces: d.data.map(t => ({name: t.name, y: t.y, base: t.base,
            text: t.text, x: t.name === 'in progress' ? null : t.x}))};
    }""")
    tasks = page.locator("h4").all_inner_texts()
    metrics = page.locator('[data-testid="stMetricValue"]').all_inner_texts()[1:]   # not the clock
    return {"gantt": gantt, "tasks": [t for t in tasks if t.startswith("Task ")], "metrics": metrics}


def test_live_cell_reports_survive_a_reload_and_export_a_plan(server, browser):
    page = tb.open_page(browser, server)
    tb.upload(page, DATA / "hard_disk_drive.csv")
    page.get_by_text("hard_disk_drive is valid: 15 components").wait_for(timeout=15_000)
    tb.go(page, "Live cell")
    # the default method is the recommended one (repair, where the person may wait at first): this test reports
    # the person's tasks from the start, so it takes the copilot, which always gives the person one
    page.locator(".st-key-live_source").get_by_text("The copilot alone, on the current product").click()
    tb.wait_idle(page)
    page.locator(".st-key-live_start button").click()
    page.locator(".st-key-live_done_human button").wait_for(timeout=20_000)
    tb.wait_idle(page)
    live_id = re.search(r"[?&]live=([A-Za-z0-9_-]+)", page.url).group(1)
    assert len(live_id) == 32                               # a secret key, not a number to guess
    assert page.get_by_text(f"Live session {live_id[:8]}: hard_disk_drive").count() == 1

    _click(page, "live_done_human")
    time.sleep(1.1)                                         # the clock moves on; reports use it
    _click(page, "live_failed_human")
    _click(page, "live_done_human")
    before = _settled(page)
    assert before["gantt"] is not None and before["metrics"][:2] == ["2 of 15", "3"]
    assert {t["name"] for t in before["gantt"]["traces"]} >= {"done", "failed"}

    page.reload()                                           # a new browser session on the same URL
    page.get_by_text(f"Live session {live_id[:8]} resumed where it was").wait_for(timeout=30_000)
    tb.wait_idle(page)
    assert _settled(page) == before
    assert page.locator('[data-testid="stException"]').count() == 0

    # Override: choosing a task keeps the box open (the rerun after the choice used to close it and hide
    # its button), and the button gives the person the task chosen
    _settled(page)
    page.get_by_text("Override: give the person another task").click()
    choice = page.locator(".st-key-live_override_task_human")
    choice.wait_for(timeout=10_000)
    tb.wait_idle(page)
    choice.get_by_role("button", name="Open").first.click()     # (drawn twice while the page redraws)
    option = page.get_by_role("option").last
    chosen = option.inner_text().split(" · ")[0].strip()
    option.click()
    tb.wait_idle(page)
    give = page.locator(".st-key-live_override_human button")
    page.wait_for_timeout(500)
    assert give.is_visible(), "the Override box closed when a task was chosen in it"
    _click(page, "live_override_human")
    assert f"Task {chosen}" in " ".join(_settled(page)["tasks"])

    for _ in range(40):                                     # report everything done, whoever is busy
        _settled(page)                                      # decide on the page as it is now, not mid-redraw
        if page.get_by_text("All 15 components are done").count():
            break
        busy = [op for op in ("human", "cobot") if _op_busy(page, op)]
        assert busy, "nobody is working, but the session is not finished"
        _click(page, f"live_done_{busy[0]}")
    page.get_by_text("All 15 components are done").wait_for(timeout=10_000)
    pages._read(page, "Live cell, finished", cards=3)       # at 1400 px: no card cut ("153 po…")
    plan = Plan.from_json(tb.download(page, "Plan (JSON)"))
    assert validate_plan(plan, load_product(DATA / "hard_disk_drive.csv")) == []
    assert plan.settings["measured"] is True and [a.outcome for a in plan.attempts].count("failed") == 1
    assert tb.download(page, "Plan (CSV)").startswith(b"task,name,operator")
    assert page.locator('[data-testid="stException"]').count() == 0
    page.close()
