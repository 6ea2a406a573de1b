"""The product table as the editor holds it: CSV bytes to a text table and back, and its problems shown.

:func:`table_from_csv` and :func:`csv_from_table` convert without changing a cell's text; the problems of a
refused table become rows (:func:`problem_rows`) or marked cells of the rows they name
(:func:`problem_cells`, :func:`highlighted_problem_rows`).
"""
from __future__ import annotations

import csv
import io

import pandas as pd

from ..csvio import CsvError, read_table
from ..errors import Problem
from ..product import MAX_BYTES, MAX_COLUMNS, MAX_ROWS, ProductError


def table_from_csv(data: bytes) -> pd.DataFrame:
    """A CSV's cells as a text table (every cell a string, nothing converted).

    Raises :class:`ProductError` when the bytes are not a readable CSV table.
    Text cells keep the file's exact values, so a bad value stays visible in
    the editor and validation names it.
    """
    try:
        header, body = read_table(data, max_bytes=MAX_BYTES, max_rows=MAX_ROWS, max_columns=MAX_COLUMNS, dialects=True)
    except CsvError as exc:
        raise ProductError(exc.problems) from None
    if len(set(header)) != len(header) or any(not h for h in header):
        raise ProductError(Problem("", "", "the header has empty or repeated column names"))
    body = [(r + [""] * len(header))[: len(header)] for r in body]
    return pd.DataFrame(body, columns=header, dtype="string").fillna("")


def csv_from_table(table: pd.DataFrame) -> bytes:
    """The table as CSV bytes (UTF-8, ``\\n`` line ends); empty rows dropped."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = [str(c) for c in table.columns]
    w.writerow(cols)
    for row in table.itertuples(index=False):
        cells = ["" if (v is None or v is pd.NA or (isinstance(v, float) and v != v)) else str(v) for v in row]
        if any(c.strip() for c in cells):
            w.writerow(cells)
    return buf.getvalue().encode("utf-8")


def problem_rows(problems: list[Problem]) -> list[dict]:
    """Problems as table rows: the component (row) id, the column, the message."""
    return [{"row (id)": p.id or "(whole file)", "column": p.column or "(whole row)", "problem": p.message}
            for p in problems]


BAD_CELL_STYLE = "background-color: #F8D7DA; color: #842029; font-weight: 600"
"""How a bad cell is marked in the table of rows with problems (a light red, dark text)."""


def problem_cells(table: pd.DataFrame, problems: list[Problem]) -> tuple[pd.DataFrame, set[tuple[int, str]]]:
    """The rows of ``table`` that problems name (by id), and the (row position, column) of each bad cell.

    A problem of a whole row marks its id cell; problems of the whole file
    mark nothing.
    """
    if table is None or "id" not in table.columns:
        return pd.DataFrame(), set()
    ids = table["id"].astype(str).str.strip()
    wanted = []
    for p in problems:
        if p.id and p.id in set(ids):
            wanted.append(p)
    keep = [i for i, v in enumerate(ids) if any(p.id == v for p in wanted)]
    sub = table.iloc[keep].reset_index(drop=True)
    cells = set()
    for p in wanted:
        for pos, v in enumerate(sub["id"].astype(str).str.strip()):
            if v == p.id:
                cells.add((pos, p.column if p.column in sub.columns else "id"))
    return sub, cells


def highlighted_problem_rows(table: pd.DataFrame, problems: list[Problem]):
    """The rows with problems as a pandas Styler, bad cells marked (``BAD_CELL_STYLE``); None if no row."""
    sub, cells = problem_cells(table, problems)
    if not len(sub):
        return None

    def style(frame: pd.DataFrame) -> pd.DataFrame:
        out = pd.DataFrame("", index=frame.index, columns=frame.columns)
        for pos, col in cells:
            out.iloc[pos, list(frame.columns).index(col)] = BAD_CELL_STYLE
        return out

    return sub.style.apply(style, axis=None)
