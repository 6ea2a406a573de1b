"""The dashboard never loses work, in a real browser: edits across pages, reloads mid-work and mid-training.

Shares the server and chromium fixtures of ``test_browser.py`` (one server for this module).
"""
from __future__ import annotations

import hashlib
import io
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


def grid_home(page):
    """Select the grid's first cell (the first row's problems cell), the grid scrolled to its top left.

    A click in the middle of the grid, then Ctrl+Home: the grid may have been scrolled by an earlier edit.
    Returns the grid's bounding box.
    """
    grid = editor_grid(page)
    grid.locator("canvas").first.wait_for(timeout=15_000)
    grid.scroll_into_view_if_needed()
    box = grid.bounding_box()
    page.mouse.click(box["x"] + 60, box["y"] + box["height"] / 2)
    time.sleep(0.2)
    page.keyboard.press("Control+Home")
    time.sleep(0.2)
    return grid.bounding_box()


def edit_cell(page, row: int, column: int, text: str):
    """Type ``text`` into the editor's cell (0-based row, column after the id) with the keyboard.

    The grid's first column is the read-only problems column: one more step right is the id.
    """
    editor = page.locator("textarea.gdg-input")
    for _ in range(3):                                           # a busy machine may drop the first click
        grid_home(page)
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


ROW = 35
"""Height of a grid row and of its header (px), as edit_cell clicks."""
BAD_BACKGROUND = (248, 215, 218)
"""``BAD_CELL_STYLE``'s background (#F8D7DA)."""


def note_background(page, row: int):
    """The main colour of the problems cell of ``row`` (the grid is a canvas: read its pixels)."""
    from PIL import Image
    box = grid_home(page)
    page.keyboard.press("Escape")
    page.mouse.move(1, 1)
    time.sleep(0.3)
    clip = {"x": box["x"] + 34, "y": box["y"] + ROW + ROW * row + 3, "width": 150, "height": ROW - 7}
    image = Image.open(io.BytesIO(page.screenshot(clip=clip))).convert("RGB")
    return max(image.getcolors(1_000_000))[1]


def note_text(page, row: int) -> str:
    """The text of the problems cell of ``row``, copied from the grid (Ctrl+C)."""
    page.evaluate("() => navigator.clipboard.writeText('-')")
    box = grid_home(page)                                        # scrolled to the top: rows where they are drawn
    page.mouse.click(box["x"] + 60, box["y"] + ROW + ROW * row + ROW // 2)
    time.sleep(0.2)
    page.keyboard.press("Control+c")
    try:
        return until(lambda: (t := page.evaluate("() => navigator.clipboard.readText()")) != "-" and t,
                     timeout=5, what="the copied cell") or ""
    except AssertionError:
        return ""
    finally:
        page.keyboard.press("Escape")


def edited_meter() -> bytes:
    table = table_from_csv(METER)
    table.loc[4, "strength"] = "3"
    return csv_from_table(table)


def reload(page, heading):
    page.reload()
    page.get_by_role("heading", name=heading, exact=True).wait_for(timeout=30_000)
    wait_idle(page)


def click_stop(page, tries=10):
    """Click Stop training until the page says the run is stopping (the button is redrawn every 0.4 s, and
    the page reruns once when the first result arrives: a click on a button being replaced can be lost)."""
    for _ in range(tries):
        page.get_by_role("button", name="Stop training").click()
        try:
            page.get_by_text("stopping after this episode").or_(page.get_by_text("KPIs of the plan")).first.wait_for(
                timeout=3_000)
            return
        except Exception:  # noqa: BLE001 - not yet: click again
            continue
    raise AssertionError("the run did not stop")


def quick_settings(page, episodes):
    page.get_by_text("More settings").click()
    set_number(page, "Training episodes", episodes)
    set_number(page, "Exact planner: time limit (s)", "0.00")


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
    page.get_by_text("KPIs of the plan").wait_for(timeout=120_000)
    wait_idle(page)
    reload(page, "Plan")                                          # F5 after training
    page.get_by_text("KPIs of the plan").wait_for(timeout=30_000)
    plan = Plan.from_json(download(page, "Plan (JSON)"))
    assert plan.product["sha256"] == hashlib.sha256(edited_meter()).hexdigest()
    assert validate_plan(plan, parse_product(edited_meter(), "electric_meter")) == []
    assert plan.settings["episodes"] == 5
    page.close()


def test_ctrl_z_takes_back_the_last_edit(server, browser):
    page = open_page(browser, server)
    edit_cell(page, 4, 2, "3")                                   # row 5, strength 2 -> 3
    page.get_by_text("(edited (case study").wait_for(timeout=15_000)
    wait_idle(page)
    page.get_by_role("heading", name="Product").click()          # out of the grid: the page's own shortcut
    assert "Ctrl + Z" in page.locator(".st-key-undo").inner_text()      # the button says its key
    page.keyboard.press("Control+z")
    until(lambda: page.get_by_text("(edited (case study").count() == 0, 15, "the edit to be taken back")
    wait_idle(page)
    assert download(page, "Download this table (CSV)") == csv_from_table(table_from_csv(METER))
    page.close()


def test_an_upload_over_edits_asks_first_and_keeps_the_edits_unless_told(server, browser, tmp_path):
    page = open_page(browser, server)
    edit_cell(page, 4, 2, "3")                                   # row 5, strength 2 -> 3
    page.get_by_text("(edited (case study").wait_for(timeout=15_000)
    wait_idle(page)
    upload = page.locator('[data-testid="stFileUploader"] input[type="file"]')
    upload.set_input_files(str(DATA / "hard_disk_drive.csv"))
    page.get_by_text("Replace your edits with it?").wait_for(timeout=15_000)
    wait_idle(page)
    page.get_by_role("button", name="Keep my edits").click()
    wait_idle(page)
    assert page.get_by_text("(edited (case study").count() >= 1
    assert download(page, "Download this table (CSV)") == edited_meter()
    other = tmp_path / "disk2.csv"                                 # another file: the uploader holds the first
    other.write_bytes((DATA / "hard_disk_drive.csv").read_bytes())
    upload.set_input_files(str(other))
    page.get_by_role("button", name="Replace my edits with disk2.csv").click()
    page.get_by_text("disk2 is valid").first.wait_for(timeout=15_000)
    page.close()


def test_a_bad_cell_is_named_in_the_grid_and_the_mark_goes_when_fixed_the_edits_kept(server, browser):
    page = open_page(browser, server)
    page.context.grant_permissions(["clipboard-read", "clipboard-write"])
    assert note_background(page, 4) == (255, 255, 255)
    edit_cell(page, 4, 2, "abc")                                 # row 5, strength 2 -> abc
    page.get_by_text("The table has 1 problem.").wait_for(timeout=15_000)
    until(lambda: note_background(page, 4) == BAD_BACKGROUND, timeout=15, what="the red problems cell")
    assert note_background(page, 3) == (255, 255, 255) and note_background(page, 5) == (255, 255, 255)
    assert note_text(page, 4) == "strength: 'abc' is not a number"
    assert note_text(page, 3) == ""
    edit_cell(page, 6, 3, "3")                                   # row 7, weight 4 -> 3, while the mark shows
    expected = table_from_csv(METER)
    expected.loc[4, "strength"], expected.loc[6, "weight"] = "abc", "3"
    assert download(page, "Download this table (CSV)") == csv_from_table(expected)   # both edits kept
    assert note_background(page, 4) == BAD_BACKGROUND
    go(page, "Plan")                                             # away and back, the table still bad
    go(page, "Product")
    page.get_by_text("The table has 1 problem.").wait_for(timeout=15_000)
    assert note_background(page, 4) == BAD_BACKGROUND and note_text(page, 4) == "strength: 'abc' is not a number"
    assert download(page, "Download this table (CSV)") == csv_from_table(expected)
    edit_cell(page, 4, 2, "3")                                   # fixed
    page.get_by_text("(edited (case study").wait_for(timeout=15_000)
    until(lambda: note_background(page, 4) == (255, 255, 255), timeout=15, what="the mark to go")
    assert note_text(page, 4) == ""
    expected.loc[4, "strength"] = "3"
    assert download(page, "Download this table (CSV)") == csv_from_table(expected)
    go(page, "Plan")
    assert page.get_by_text("Product: electric_meter, 35 components (edited").count() == 1
    go(page, "Product")
    page.get_by_text("(edited (case study").wait_for(timeout=15_000)
    assert download(page, "Download this table (CSV)") == csv_from_table(expected)
    assert note_background(page, 4) == (255, 255, 255)
    page.close()


def test_a_reload_during_training_finds_the_job_and_can_stop_it(server, browser):
    page = open_page(browser, server, "Plan")
    quick_settings(page, 5000)
    # with cobot failures there is no early stopping: the run is still going when Stop is clicked,
    # however slow the machine is (a deterministic run can end on its own within seconds)
    page.get_by_text("Cobot failures").click()
    wait_idle(page)
    page.get_by_role("button", name="Train and plan").click()
    page.get_by_text("of 5000").first.wait_for(timeout=30_000)
    reload(page, "Plan")
    page.get_by_text("of 5000").first.wait_for(timeout=15_000)     # the same job, found again
    assert page.get_by_role("button", name="Train and plan").is_disabled()
    click_stop(page)
    page.get_by_text("KPIs of the plan").wait_for(timeout=60_000)
    assert page.get_by_text("stopped early").count() >= 1
    page.close()


def test_the_exact_plan_shows_while_the_agents_train_and_the_page_says_which_plan_it_is(server, browser):
    page = open_page(browser, server, "Plan")
    quick_settings(page, 5000)
    set_number(page, "Exact planner: time limit (s)", "20.00")
    page.get_by_text("Cobot failures").click()          # no early stopping: training is still going on below
    wait_idle(page)
    page.get_by_role("button", name="Train and plan").click()
    page.get_by_text("KPIs so far (the agents are training)").wait_for(timeout=30_000)
    assert page.get_by_text("of 5000").count() >= 1                       # training goes on meanwhile
    assert page.get_by_text("The plan: the ").count() >= 1
    click_stop(page)
    page.get_by_text("KPIs of the plan").wait_for(timeout=60_000)
    plan = Plan.from_json(download(page, "Plan (JSON)"))
    assert plan.settings["method"] in ("exact", "learned", "copilot")
    assert set(plan.extra["candidates"]) == {"exact", "learned", "copilot"}
    page.close()
