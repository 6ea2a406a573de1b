"""How a CSV file is written: its encoding, its separator, its decimal mark (a pure function of its bytes).

European Excel saves "CSV" with semicolons between cells, decimal commas
(``1,5``) and, unless told "CSV UTF-8", in Windows-1252. :func:`sniff`
detects these and gives the text the CSV reader parses, with decimal commas
turned into points, and a note for people that says how the file was read
(empty for a plain UTF-8, comma-separated file). The one CSV reader calls it.
"""
from __future__ import annotations

import re
from typing import NamedTuple


class Dialect(NamedTuple):
    text: str
    """The decoded text (decimal commas of a semicolon file already turned into points)."""
    delimiter: str
    note: str
    """How the file was read, for people; "" for UTF-8 with commas."""


_QUOTED = re.compile(r'"(?:[^"]|"")*"')
"""A quoted cell as the ``csv`` module reads it: ``""`` is one quote, and separators and newlines inside are text."""
_PLAIN = re.compile(r"[^;\r\n]*")
"""An unquoted cell (a quote inside one is a plain character), or what follows a quoted cell's closing quote."""
_DECIMAL_CELL = re.compile(r'("?)(-?\d+),(\d+)\1')
"""A whole cell that is a number with a decimal comma, quoted or not."""


def _cell_end(text: str, pos: int) -> int | None:
    """Where the cell starting at ``pos`` ends (at its separator, newline or the end); None for a quote never closed."""
    if text.startswith('"', pos):
        quoted = _QUOTED.match(text, pos)
        if quoted is None:
            return None
        pos = quoted.end()
    return _PLAIN.match(text, pos).end()


def _decimal_points(text: str) -> tuple[str, int]:
    """``text`` with each cell that is a decimal-comma number given a point, and how many were.

    The text is split into cells as the ``csv`` module splits it (semicolons, newlines, quotes), so
    a quoted text cell such as ``"M4;2,5;long"`` is one cell, left as it is; all else is kept byte
    for byte. From a quote that is never closed on (the reader refuses such a file) nothing is changed.
    """
    out, n, pos = [], 0, 0
    while pos < len(text):
        end = _cell_end(text, pos)
        if end is None:
            break
        cell = text[pos:end]
        if _DECIMAL_CELL.fullmatch(cell):
            cell, n = cell.replace(",", "."), n + 1
        out.append(cell)
        sep = 2 if text.startswith("\r\n", end) else 1       # the separator: ";", "\r\n", "\r" or "\n"
        out.append(text[end:end + sep])
        pos = end + sep
    out.append(text[pos:])
    return "".join(out), n


def _header(text: str) -> str:
    for line in text.splitlines():
        if line.strip():
            return line
    return ""


def sniff(data: bytes) -> Dialect:
    """Decode ``data`` (UTF-8, else Windows-1252) and find its separator (``,``, ``;`` or tab).

    Raises :class:`UnicodeDecodeError` when the bytes are neither UTF-8 nor Windows-1252.
    """
    notes = []
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):   # UTF-16 (or 32): not read as Windows-1252 gibberish
        raise UnicodeDecodeError("utf-16", data, 0, 2, "UTF-16 text: save the file as CSV UTF-8")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("cp1252")          # raises for the five bytes Windows-1252 does not define
        notes.append("Windows-1252 text (not UTF-8)")
    header = _header(text)
    counts = {d: header.count(d) for d in (",", ";", "\t")}
    delimiter = max(counts, key=lambda d: (counts[d], d == ","))
    if counts[delimiter] == 0:
        delimiter = ","
    if delimiter == ";":
        notes.append("semicolon-separated")
        text, n = _decimal_points(text)
        if n:
            notes.append("decimal commas read as points")
    elif delimiter == "\t":
        notes.append("tab-separated")
    note = ("Read as " + ", ".join(notes) + " (as European Excel saves CSV files).") if notes else ""
    return Dialect(text, delimiter, note)
