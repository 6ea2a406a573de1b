"""hrc_core.dashboard.editor_grid: the Product page's grid and its problems column."""
from __future__ import annotations

import pandas as pd

from conftest import DATA, csv_bytes, mini_rows
from hrc_core.dashboard.product_slot import ProductSlot
from hrc_core.dashboard.product_table import csv_from_table, table_from_csv
from hrc_core.errors import Problem

METER = (DATA / "electric_meter.csv").read_bytes()


def test_the_grids_problems_column_follows_the_recorded_edits_over_unchanged_data():
    from hrc_core.dashboard.editor_grid import PROBLEMS_COLUMN, grid_after_edits, table_from_editor
    from hrc_core.dashboard.product_table import BAD_CELL_STYLE
    slot = ProductSlot()
    assert slot.open(METER, "electric_meter", "case study") == []
    plain, column = slot.editor_grid(None)
    assert column == PROBLEMS_COLUMN and list(plain.columns) == [column] + list(table_from_csv(METER).columns)
    assert plain[column].tolist() == [""] * 35                     # no problems: no Styler, an empty column
    edits = {"edited_rows": {4: {"strength": "abc"}, 1: {"weight": "3"}}, "added_rows": [], "deleted_rows": [0]}
    styled, _ = slot.editor_grid(edits)
    assert styled.data.equals(plain)                               # the data the widget is given does not change
    shown = styled.to_html()
    css, body = shown.split("</style>")
    assert "strength: " in body and "is not a number" in body and body.count("is not a number") == 1
    # deleting row 0 (id 1) leaves other rows naming it: each note stays at its row's own position
    ids = {p.id for p in slot.draft_problems}
    assert "5" in ids and "1" not in ids and slot.product.n == 35
    marked = {int(c.split("_col0")[0].rsplit("_row", 1)[1]) for c in css.split() if "_col0" in c}
    assert marked == {int(i) - 1 for i in ids}                    # ids 1..35 sit at positions 0..34
    assert BAD_CELL_STYLE.split(";")[0] in css
    # the table read back (what is validated, saved and downloaded) has no problems column, edits kept
    table, kept = grid_after_edits(plain, column, edits)
    assert kept == 34 and column not in table.columns and table.loc[1, "weight"] == "3"
    assert column not in csv_from_table(table).decode().splitlines()[0].split(",")
    assert table_from_editor(plain, column).equals(table_from_csv(METER))
    fixed, _ = slot.editor_grid({"edited_rows": {4: {"strength": "3"}}, "added_rows": [], "deleted_rows": []})
    assert isinstance(fixed, pd.DataFrame) and fixed.equals(plain) and slot.draft_problems == []


def test_a_deleted_row_moves_no_note_and_an_added_row_gets_none():
    from hrc_core.dashboard.editor_grid import editor_frame, grid_after_edits, row_problem_notes
    frame, column = editor_frame(table_from_csv(csv_bytes(mini_rows())))
    # row 3 (id 3) deleted and a bad row added with the deleted row's position as its label
    table, kept = grid_after_edits(frame, column, {"edited_rows": {1: {"weight": "heavy"}},
                                                   "added_rows": [{"id": "9", "weight": "x"}], "deleted_rows": [3]})
    problems = [Problem("2", "weight", "not a number"), Problem("9", "weight", "not a number"),
                Problem("", "", "the whole file")]
    assert row_problem_notes(table, problems, kept) == {1: "weight: not a number"}


def test_a_product_column_named_problems_is_kept_and_the_notes_take_another_name():
    from hrc_core.dashboard.editor_grid import editor_frame, table_from_editor
    from conftest import HEADER
    rows = [r + ["kept"] for r in mini_rows()]
    table = table_from_csv(csv_bytes(rows, HEADER + ["problems"]))
    frame, column = editor_frame(table)
    assert column != "problems" and "problems" in frame.columns
    assert table_from_editor(frame, column).equals(table)
