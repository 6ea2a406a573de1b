"""Every page at 1400 px in a real browser: no KPI card cuts its label or its figure, no figure's title runs
past its figure, no legend covers an axis title (issue 25: "153 po…", "3 chan…", "Ma…", a cut Pareto title,
a legend over the Gantt's time axis, the ternary's environmental corner over its ticks).

Uses the helpers of test_browser.py (Debian's chromium through Playwright; skipped with the reason when it is
missing), on a server of its own whose study folder holds a small finished study.
"""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core.study import SerialExecutor, parse_study, run_study

pytestmark = pytest.mark.browser
tb = pytest.importorskip("test_browser", reason="the browser fixtures are not available")
browser = tb.browser                       # the module-scoped chromium, as a fixture of this module
results = pytest.importorskip("test_browser_results", reason="the Gantt's checks are not available")

CUT_METRICS = """() => {
    const cut = [];
    document.querySelectorAll('[data-testid="stMetric"]').forEach(m => {
        m.querySelectorAll('[data-testid="stMetricLabel"] div, [data-testid="stMetricLabel"] p, '
                           + '[data-testid="stMetricValue"] div, [data-testid="stMetricValue"] p').forEach(e => {
            if (e.scrollWidth > e.clientWidth + 1) cut.push(m.innerText.replace(/\\n+/g, ' | '));
        });
    });
    return {count: document.querySelectorAll('[data-testid="stMetric"]').length, cut: [...new Set(cut)]};
}"""
"""The cards on the page, and those whose label or value overflows its box (Streamlit then ends it with …)."""

FIGURE_OVERLAPS = """() => {
    const box = e => e.getBoundingClientRect();
    const meet = (a, b) => a.left < b.right - 1 && b.left < a.right - 1
                           && a.top < b.bottom - 1 && b.top < a.bottom - 1;
    const out = [];
    document.querySelectorAll('.js-plotly-plot').forEach(fig => {
        const title = fig.querySelector('.gtitle');
        const name = title ? title.textContent : '(untitled)';
        const frame = box(fig);
        if (title && box(title).width > 0
            && (box(title).right > frame.right + 1 || box(title).left < frame.left - 1))
            out.push(`${name}: the title runs past the figure`);
        const legend = fig.querySelector('.legend');
        const axisTitles = [...fig.querySelectorAll(
            '.g-xtitle text, .g-ytitle text, .g-x2title text, .g-x3title text')];
        if (legend) axisTitles.forEach(t => {
            if (box(t).width > 0 && meet(box(legend), box(t)))
                out.push(`${name}: the legend covers "${t.textContent}"`);
        });
        const corners = [...fig.querySelectorAll('.g-atitle text, .g-btitle text, .g-ctitle text')];
        const ticks = [...fig.querySelectorAll('.aaxis text, .baxis text, .caxis text')];
        const bar = fig.querySelector('.colorbar');
        corners.forEach(t => {
            ticks.forEach(k => {
                if (meet(box(t), box(k))) out.push(`${name}: "${t.textContent}" covers tick ${k.textContent}`);
            });
            if (bar && meet(box(t), box(bar))) out.push(`${name}: "${t.textContent}" covers the colour scale`);
        });
    });
    return out;
}"""
"""What a figure draws over itself: a title past its edge, a legend on an axis title, a ternary corner's title on
a tick label or the colour scale."""


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    studies = tmp_path_factory.mktemp("studies")
    doc = {"study": {"name": "tiny simplex", "products": [str(DATA / "template.csv")], "planner": "greedy",
                     "seeds": [0], "history": False}, "grid": {"weights": {"simplex": 10}}}
    run_study(parse_study(doc), studies / "tiny", SerialExecutor(), progress=lambda p: None)
    with tb.streamlit_server(tmp_path_factory, HRC_STUDY_DIR=str(studies)) as url:
        yield url


def _read(page, where: str, cards: int = 0) -> None:
    """The page's cards whole (at least ``cards`` of them) and its figures clear of themselves."""
    tb.wait_idle(page)
    page.wait_for_timeout(1500)                 # plotly lays its figures out after the script ends
    metrics = page.evaluate(CUT_METRICS)
    assert metrics["count"] >= cards, f"{where}: {metrics['count']} cards, expected {cards}"
    assert metrics["cut"] == [], f"{where}: cut cards {metrics['cut']}"
    assert page.evaluate(FIGURE_OVERLAPS) == [], where
    assert page.locator('[data-testid="stException"]').count() == 0, where


def test_every_page_at_1400_px_shows_whole_cards_and_clear_figures(server, browser):
    page = tb.open_page(browser, server, "Product")
    _read(page, "Product")
    tb.prepare(page, episodes=5)                                  # the meter: times in time units
    page.get_by_role("button", name="Train and plan").click()
    tb.wait_result(page)
    _read(page, "Plan, the result", cards=12)
    bars = page.evaluate(results.GANTT_BARS)                     # the meter's 35 bars: each with its id
    assert bars["bars"] >= 35 and bars["labelled"] == bars["bars"], bars
    tb.go(page, "History")
    page.get_by_text("Makespan (time units)").first.wait_for(timeout=30_000)
    _read(page, "History, a run open", cards=12)
    assert page.get_by_text("electric_meter").count() >= 1     # the run is named for its product
    page.locator('[data-testid="stSidebarNavLink"]', has_text="Trade offs").click()    # its heading: Trade-offs
    page.get_by_role("heading", name="Trade-offs").wait_for(timeout=30_000)
    page.get_by_text("Makespan (s)").first.wait_for(timeout=30_000)        # the template gives task times
    _read(page, "Trade-offs, a point", cards=12)
    # a point chosen is kept with the session: a reload shows the same point and its weights
    row = page.locator('.st-key-to_row input[role="combobox"]')
    row.click()
    row.press("ArrowDown")                                       # the list opens on the arrow key
    page.get_by_role("option").nth(1).wait_for(timeout=15_000)
    page.get_by_role("option").nth(1).click()
    tb.wait_idle(page)
    chosen = page.get_by_text("The Plan page's weights are this point's")
    chosen.wait_for(timeout=15_000)
    said = chosen.inner_text()
    page.reload()
    page.get_by_role("heading", name="Trade-offs").wait_for(timeout=30_000)
    tb.wait_idle(page)
    page.get_by_text("The Plan page's weights are this point's").wait_for(timeout=15_000)
    assert page.get_by_text("The Plan page's weights are this point's").inner_text() == said
    tb.go(page, "Ergonomics")
    assert tb.download(page, "Download the sample angles file (CSV)") == (DATA / "standing_fan_angles.csv").read_bytes()
    tb.upload(page, DATA / "standing_fan_angles.csv")
    page.get_by_text("Risk per task and body part").wait_for(timeout=30_000)
    # the fan's file names its tasks by number only: the page says so before it applies them to the meter
    # (drawn after the risk table: waited for, as the other texts here, not read at once)
    page.get_by_text("nothing in the file says it is for").wait_for(timeout=15_000)
    assert page.get_by_text("nothing in the file says it is for").count() == 1
    _read(page, "Ergonomics, the sample")
    page.close()
