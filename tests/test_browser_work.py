"""The dashboard never loses work, in a real browser: edits across pages, reloads mid-work and mid-training.

Shares the server and chromium fixtures of ``test_browser.py`` (one server for this module).
"""
from __future__ import annotations

import hashlib
import time

import pytest

from conftest import DATA
from test_browser import browser, download, go, open_page, server, set_number, until, wait_idle  # noqa: F401
from hrc_core.dashboard.app_state import csv_from_table, table_from_csv
from hrc_core.plan import Plan, validate_plan
from hrc_core.product import parse_product

pytestmark = pytest.mark.browser
METER = (DATA / "electric_meter.csv").read_bytes()


def editor_grid(page):
    """The Product page's editable grid (the tables of problems above it are grids too)."""
    return page.locator('[class*="st-key-editor-"] [data-testid="stDataFrame"]').first


def edit_cell(page, row: int, column: int, text: str):
    """Type ``text`` into the editor's cell (0-based row, column after the id) with the keyboard.

    The grid's first column is the read-only problems column: the click lands there, one more step right is the id.
    """
    grid = editor_grid(page)
    grid.locator("canvas").first.wait_for(timeout=15_000)
    box = grid.bounding_box()
    editor = page.locator("textarea.gdg-input")
    for _ in range(3):                                           # a busy machine may drop the first click
        page.mouse.click(box["x"] + 60, box["y"] + 35 + 17)      # the first row's problems cell
        time.sleep(0.3)
        for _ in range(row):
            page.keyboard.press("ArrowDown")
        for _ in range(column + 1):
            page.keyboard.press("ArrowRight")
        page.keyboard.press("Enter")
        try:
            editor.wait_for(timeout=3_000)
            break
        except Exception:  # noqa: BLE001 - try again
            page.keyboard.press("Escape")
    editor.fill(text)
    editor.press("Enter")
    time.sleep(0.5)
    wait_idle(page)


def edited_meter() -> bytes:
    table = table_from_csv(METER)
    table.loc[4, "strength"] = "3"
    return csv_from_table(table)


def reload(page, heading):
    page.reload()
    page.get_by_role("heading", name=heading, exact=True).wait_for(timeout=30_000)
    wait_idle(page)


def quick_settings(page, episodes):
    page.get_by_text("More settings").click()
    set_number(page, "Training episodes", episodes)
    set_number(page, "Exact optimum: time limit (s)", "0.00")


def test_an_edit_survives_page_changes_and_reloads_and_is_what_is_planned(server, browser):
    page = open_page(browser, server)
    edit_cell(page, 4, 2, "3")                                   # row 5, strength 2 -> 3
    page.get_by_text("(edited (case study").wait_for(timeout=15_000)
    key = page.url.split("s=")[1]
    go(page, "Plan")
    assert page.get_by_text("Product: electric_meter, 35 components (edited").count() == 1
    go(page, "Product")
    page.get_by_text("(edited (case study").wait_for(timeout=15_000)
    assert download(page, "Download this table (CSV)") == edited_meter()
    reload(page, "Product")                                       # F5 mid-work
    assert page.url.split("s=")[1] == key
    page.get_by_text("(edited (case study").wait_for(timeout=15_000)

    go(page, "Plan")
    quick_settings(page, 5)
    page.get_by_role("button", name="Train and plan").click()
    page.get_by_text("KPIs of the learned plan").wait_for(timeout=120_000)
    wait_idle(page)
    reload(page, "Plan")                                          # F5 after training
    page.get_by_text("KPIs of the learned plan").wait_for(timeout=30_000)
    plan = Plan.from_json(download(page, "Plan (JSON)"))
    assert plan.product["sha256"] == hashlib.sha256(edited_meter()).hexdigest()
    assert validate_plan(plan, parse_product(edited_meter(), "electric_meter")) == []
    assert plan.settings["episodes"] == 5
    page.close()


def test_a_reload_during_training_finds_the_job_and_can_stop_it(server, browser):
    page = open_page(browser, server, "Plan")
    quick_settings(page, 5000)
    page.get_by_role("button", name="Train and plan").click()
    page.get_by_text("of 5000").first.wait_for(timeout=30_000)
    reload(page, "Plan")
    page.get_by_text("of 5000").first.wait_for(timeout=15_000)     # the same job, found again
    assert page.get_by_role("button", name="Train and plan").is_disabled()
    page.get_by_role("button", name="Stop training").click()
    page.get_by_text("KPIs of the learned plan").wait_for(timeout=60_000)
    assert page.get_by_text("stopped early").count() >= 1
    page.close()
