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


_DECIMAL_COMMA = re.compile(r'(^|;)("?)(-?\d+),(\d+)\2(?=;|\r?$)', re.MULTILINE)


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
        text, n = _DECIMAL_COMMA.subn(lambda m: f"{m[1]}{m[2]}{m[3]}.{m[4]}{m[2]}", text)
        # a second pass: neighbouring cells share a separator, so every other one was skipped
        text, n2 = _DECIMAL_COMMA.subn(lambda m: f"{m[1]}{m[2]}{m[3]}.{m[4]}{m[2]}", text)
        if n + n2:
            notes.append("decimal commas read as points")
    elif delimiter == "\t":
        notes.append("tab-separated")
    note = ("Read as " + ", ".join(notes) + " (as European Excel saves CSV files).") if notes else ""
    return Dialect(text, delimiter, note)
