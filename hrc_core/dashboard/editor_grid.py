"""The Product page's editor grid and its read-only problems column.

What the grid is given (:func:`editor_frame`), the table it shows after the edits its widget recorded
(:func:`grid_after_edits`), each row's problems as a short note (:func:`row_problem_notes`) written in by a
Styler (:func:`grid_styler`), and the product table read back without that column (:func:`table_from_editor`).
"""
from __future__ import annotations

import pandas as pd

from ..errors import Problem
from .product_table import BAD_CELL_STYLE


PROBLEMS_COLUMN = "problems"
"""The read-only column at the left of the Product page's grid naming each row's problems (never part of the
product: :func:`table_from_editor` drops it)."""


def problems_column_name(columns) -> str:
    """:data:`PROBLEMS_COLUMN`, or a variant of it that is not one of ``columns`` (a product may have an extra
    column of that name)."""
    names = {str(c) for c in columns}
    name = PROBLEMS_COLUMN
    while name in names:
        name = f"({name})"
    return name


def editor_frame(table: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """What the grid is given: ``table`` with an empty problems column first, and that column's name.

    The column's cells stay empty in the data: the problems are written in by the Styler of
    :func:`grid_styler` only, so the data given to the editor (its widget identity) does not change when the
    problems do, and the user's pending edits are kept.
    """
    name = problems_column_name(table.columns)
    frame = table.reset_index(drop=True)
    frame.insert(0, name, pd.Series([""] * len(frame), dtype="string"))
    return frame, name


def table_from_editor(edited: pd.DataFrame, column: str) -> pd.DataFrame:
    """The product table in the edited grid: the grid without its problems column."""
    return edited.drop(columns=[column], errors="ignore")


def grid_after_edits(frame: pd.DataFrame, column: str, edits: dict | None) -> tuple[pd.DataFrame, int]:
    """The product table the grid shows, from the data it was given and the edits its widget recorded
    (Streamlit's ``{"edited_rows", "added_rows", "deleted_rows"}``), and how many of its rows come from that
    data.

    The page needs it *before* it draws the grid, to write the problems in: the grid's data stays the same
    (so its edits are kept) and only the notes change. The rows of the data keep their position as label;
    added rows follow.
    """
    edits = edits or {}
    table = table_from_editor(frame, column).copy()
    for row, changes in (edits.get("edited_rows") or {}).items():
        pos = int(row)
        if 0 <= pos < len(table):
            for col, value in (changes or {}).items():
                if col in table.columns:
                    table.iloc[pos, table.columns.get_loc(col)] = "" if value is None else str(value)
    deleted = {int(r) for r in (edits.get("deleted_rows") or []) if 0 <= int(r) < len(table)}
    table = table.drop(index=sorted(deleted))
    kept = len(table)
    added = [{c: "" if (row or {}).get(c) is None else str(row[c]) for c in table.columns}
             for row in (edits.get("added_rows") or [])]
    if added:
        table = pd.concat([table, pd.DataFrame(added, columns=table.columns, dtype="string")],
                          ignore_index=False)
    return table, kept


def row_problem_notes(edited: pd.DataFrame, problems: list[Problem], kept_rows: int) -> dict[int, str]:
    """The short note of each row of the grid's data that has problems, by its position in that data.

    ``edited`` is the grid read back (its first ``kept_rows`` rows are rows of the data it was given, in order,
    labelled by their position there; after them come the rows the user added, which a note cannot reach).
    A note names the bad column and the message ("strength: must be ..."), several joined by "; ".
    Problems of the whole file (no id) are not noted here.
    """
    if edited is None or "id" not in edited.columns:
        return {}
    by_id: dict[str, list[str]] = {}
    for p in problems:
        if p.id:
            by_id.setdefault(p.id, []).append(f"{p.column}: {p.message}" if p.column else p.message)
    notes = {}
    kept = max(0, min(kept_rows, len(edited)))
    for label, value in zip(edited.index[:kept], edited["id"].iloc[:kept]):
        key = "" if value is None or value is pd.NA or (isinstance(value, float) and value != value) else str(value)
        key = key.strip()
        if key in by_id:
            notes[int(label)] = "; ".join(dict.fromkeys(by_id[key]))
    return notes


def grid_styler(frame: pd.DataFrame, column: str, notes: dict[int, str]):
    """``frame`` (from :func:`editor_frame`) as a Styler that writes each note in the problems column, the
    cell marked (:data:`BAD_CELL_STYLE`); other cells are left as they are. None when the table is too large
    for a Styler (pandas' ``styler.render.max_elements``): the grid is then shown without notes.
    """
    if frame.size > int(pd.get_option("styler.render.max_elements")):
        return None
    styler = frame.style
    notes = {pos: text for pos, text in notes.items() if 0 <= pos < len(frame)}
    by_text: dict[str, list[int]] = {}
    for pos, text in notes.items():                      # one format call per distinct note, not per row
        by_text.setdefault(text, []).append(pos)
    for text, rows in by_text.items():
        styler = styler.format(lambda _v, text=text: text, subset=pd.IndexSlice[rows, [column]])

    def style(data: pd.DataFrame) -> pd.DataFrame:
        out = pd.DataFrame("", index=data.index, columns=data.columns)
        for pos in notes:
            out.loc[pos, column] = BAD_CELL_STYLE
        return out

    return styler.apply(style, axis=None)
