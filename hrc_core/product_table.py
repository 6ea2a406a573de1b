"""The product CSV table (SPEC §1): its columns, its limits, and the checks of its cells.

:func:`read_rows` turns a file's bytes into rows by column name; the other
checks go through its header, its ids and every cell, and say what is wrong
as :class:`~hrc_core.errors.Problem` s naming the row id and the column. Nothing
here raises for bad input: :func:`hrc_core.product.parse_product` collects the
problems, refuses the file with them all and builds the :class:`Product` from
the values that pass. ``hrc_core.product`` re-exports the columns and limits.
"""
from __future__ import annotations

import math
from collections import Counter

from .csvio import CsvError, read_table
from .errors import Problem

# ---------------------------------------------------------------- limits
MAX_BYTES = 2_000_000
"""Largest product file accepted, in bytes (a 2,000-row table is ~300 kB)."""
MAX_ROWS = 2_000
"""Most components a product may have."""
MAX_ID_LENGTH = 64
"""Longest id or tool label accepted."""
MAX_COLUMNS = 256
"""Most columns a product file may have (the 20 of SPEC §1 and extra ones)."""
MAX_FEATURE = 1_000_000.0
"""Largest feature or feasibility value accepted (the shipped products stay below 20)."""
MAX_TIME = 86_400.0
"""Longest nominal task time accepted, in seconds (one day)."""
MAX_LINKS = 50_000
"""Most ids a product may list in ``connections`` and ``predecessors`` together (25 per component
for the largest product): it bounds the graphs that validation builds, hence its time and memory."""
MAX_PROBLEMS = 1_000
"""At most this many problems are listed for one file; the rest are counted."""
MAX_UNKNOWN_LISTED = 5
"""Unknown ids named per cell; the rest are counted."""

# ---------------------------------------------------------------- columns
NUMBER_COLUMNS = ("strength", "weight", "size", "positioning", "accessibility",
                  "liaison_score", "liaison_property",
                  "human_feasibility", "cobot_feasibility")
BINARY_COLUMNS = ("destructive", "hazardous", "origin")
REQUIRED_COLUMNS = ("id", "strength", "weight", "size", "positioning", "accessibility",
                    "destructive", "liaison_score", "liaison_property", "hazardous",
                    "ergonomic_risk", "human_feasibility", "cobot_feasibility", "tool",
                    "connections", "origin")
OPTIONAL_COLUMNS = ("name", "predecessors", "human_time", "cobot_time")
ALL_COLUMNS = REQUIRED_COLUMNS[:1] + ("name",) + REQUIRED_COLUMNS[1:] + OPTIONAL_COLUMNS[1:]
ERGONOMIC_LEVELS = {"low": 0.0, "medium": 0.5, "high": 1.0}
ERGONOMIC_LABELS = {0.0: "Low", 0.5: "Medium", 1.0: "High"}


# ---------------------------------------------------------------- the table
def read_rows(data: bytes) -> tuple[list[dict], list[str], list[Problem]]:
    """The rows of a product CSV's bytes (a dict per row, by column name), its header, and the
    problems that stop it being read as a table: when there are any, the rows are not to be used."""
    try:
        header, body = read_table(data, max_bytes=MAX_BYTES, max_rows=MAX_ROWS, max_columns=MAX_COLUMNS,
                                  empty_hint=": expected a CSV with a header row and one row per component",
                                  dialects=True)
    except CsvError as exc:
        return [], [], list(exc.problems)
    if len(header) < 2:
        return [], header, [Problem("", "", "this does not look like a CSV file: the first line has no "
                                    "comma-separated column names")]
    counts = Counter(header)
    dupes = sorted(h for h, k in counts.items() if k > 1)
    if dupes:
        return [], header, [Problem("", h, "the column appears more than once") for h in dupes]
    if not body:
        return [], header, [Problem("", "", "the file has a header but no component rows")]
    rows, problems = [], []
    for k, r in enumerate(body, start=1):
        if len(r) != len(header):
            rid = r[header.index("id")].strip() if "id" in header and len(r) > header.index("id") else ""
            problems.append(Problem(rid or f"row {k}", "",
                                    f"the row has {len(r)} fields but the header has {len(header)}"))
            continue
        rows.append(dict(zip(header, r)))
    return rows, header, problems


def column_problems(header: list[str]) -> list[Problem]:
    """The required columns the header lacks (with a hint for a name in the wrong case), and a
    nominal time column without its pair."""
    problems = []
    header_set = set(header)
    for col in (c for c in REQUIRED_COLUMNS if c not in header_set):
        near = [h for h in header if h.strip().lower() == col]
        hint = f" (found {near[0]!r}: names are exact and lower case)" if near else ""
        problems.append(Problem("", col, f"required column is missing{hint}"))
    if ("human_time" in header_set) != ("cobot_time" in header_set):
        have = "human_time" if "human_time" in header_set else "cobot_time"
        other = "cobot_time" if have == "human_time" else "human_time"
        problems.append(Problem("", other, f"column {have!r} is present, so {other!r} must be too "
                                "(nominal times come in pairs)"))
    return problems


def check_ids(rows: list[dict], problems: list) -> tuple[list[str], set[str]]:
    """Each row's label (its id, or ``row N`` where it has none) and the set of valid ids; an
    empty, over-long, duplicate id or one with ``;`` adds a problem."""
    ids: list[str] = []
    seen: dict[str, int] = {}
    for k, row in enumerate(rows, start=1):
        rid = row.get("id", "").strip()
        label = rid or f"row {k}"
        if not rid:
            problems.append(Problem(label, "id", "the id is empty"))
        elif len(rid) > MAX_ID_LENGTH:
            problems.append(Problem(f"row {k}", "id", f"the id is longer than {MAX_ID_LENGTH} characters"))
        elif ";" in rid:
            problems.append(Problem(label, "id", "an id may not contain ';'"))
        elif rid in seen:
            problems.append(Problem(rid, "id", f"duplicate id (rows {seen[rid]} and {k})"))
        else:
            seen[rid] = k
        ids.append(label)
    return ids, set(seen)


def links_problem(rows: list[dict], ids: list[str], header: set) -> Problem | None:
    """The problem of a file that lists more than :data:`MAX_LINKS` ids in its graph columns (None if not)."""
    cols = [c for c in ("connections", "predecessors") if c in header]
    counts = [sum(row[c].count(";") + 1 for c in cols if row[c].strip()) for row in rows]
    total = sum(counts)
    if total <= MAX_LINKS:
        return None
    most = max(range(len(rows)), key=counts.__getitem__)
    return Problem("", " and ".join(cols), f"the file lists {total:,} ids in {' and '.join(cols)}; the limit is "
                   f"{MAX_LINKS:,} (about {MAX_LINKS // MAX_ROWS} per component for the largest product); "
                   f"row id {ids[most]!r} alone lists {counts[most]:,}")


def checked_rows(rows: list[dict], ids: list[str], known: set, header: list[str],
                 problems: list) -> list[tuple[dict, str, dict]]:
    """(row, id, values) of every row whose cells all pass :func:`cell_values`; the others add their
    problems. Past :data:`MAX_PROBLEMS` problems the remaining rows are left unchecked, and said so first."""
    has_pred_col = "predecessors" in header
    has_times = "human_time" in header and "cobot_time" in header
    out = []
    for k, (row, rid) in enumerate(zip(rows, ids), start=1):
        if len(problems) >= MAX_PROBLEMS:
            problems.insert(0, Problem("", "", f"more than {MAX_PROBLEMS:,} problems: rows {k} to {len(rows)} "
                                       "were not checked; fix these first"))
            break
        p0 = len(problems)
        vals = cell_values(row, rid, known, problems, has_pred_col, has_times)
        if len(problems) == p0:
            out.append((row, rid, vals))
    return out


def cell_values(row: dict, rid: str, known: set, problems: list, has_pred_col: bool,
                has_times: bool) -> dict:
    """The values of one row's cells by column (the features, ``tool``, the id lists and the nominal
    times, None where the product gives none); a cell that breaks its column's rule adds a problem
    (its value is then None)."""
    vals: dict = {}
    for col in NUMBER_COLUMNS:
        vals[col] = _number(row[col], rid, col, problems, minimum=0.0, maximum=MAX_FEATURE)
    lp = vals["liaison_property"]
    if lp is not None and not (1.0 <= lp <= 2.0):
        problems.append(Problem(rid, "liaison_property", f"must be between 1 and 2, got {row['liaison_property'].strip()!r}"))
    for col in BINARY_COLUMNS:
        vals[col] = _binary(row[col], rid, col, problems)
    vals["ergonomic_risk"] = _ergonomic(row["ergonomic_risk"], rid, problems)
    tool = row["tool"].strip()
    if not tool:
        problems.append(Problem(rid, "tool", "the tool is empty (every task needs one tool)"))
    elif len(tool) > MAX_ID_LENGTH:
        problems.append(Problem(rid, "tool", f"longer than {MAX_ID_LENGTH} characters"))
    vals["tool"] = tool
    vals["connections"] = _id_list(row["connections"], rid, "connections", known, problems)
    vals["predecessors"] = (_id_list(row["predecessors"], rid, "predecessors", known, problems)
                            if has_pred_col else ())
    times = (None, None)
    if has_times:
        times = tuple(_number(row[col], rid, col, problems, minimum=0.0, positive=True, maximum=MAX_TIME,
                              unit=" s")
                      for col in ("human_time", "cobot_time"))
    vals["human_time"], vals["cobot_time"] = times
    return vals


def origin_problems(rows: list[dict], ids: list[str]) -> list[Problem]:
    """A problem unless exactly one row has ``origin`` = 1 (the base)."""
    origins = [r for r, row in zip(ids, rows) if row["origin"].strip() in ("1", "1.0")]
    if not origins:
        return [Problem("", "origin", "no row has origin = 1: exactly one component must be the base")]
    if len(origins) > 1:
        return [Problem(origins[1], "origin",
                        f"several rows have origin = 1 ({', '.join(origins[:10])}); exactly one must")]
    return []


# ---------------------------------------------------------------- cells
def _number(text: str, rid: str, col: str, problems: list, minimum: float | None = None,
            positive: bool = False, maximum: float | None = None, unit: str = "") -> float | None:
    s = text.strip()
    if not s:
        problems.append(Problem(rid, col, "the value is empty; a number is needed"))
        return None
    try:
        v = float(s)
    except ValueError:
        problems.append(Problem(rid, col, f"{_short(s)!r} is not a number"))
        return None
    if not math.isfinite(v):
        bound = f" (at most {maximum:,.0f}{unit})" if maximum is not None else ""
        problems.append(Problem(rid, col, f"{_short(s)!r} is not a finite number{bound}"))
        return None
    if positive and v <= 0:
        problems.append(Problem(rid, col, f"must be greater than 0, got {_short(s)}"))
        return None
    if minimum is not None and v < minimum:
        problems.append(Problem(rid, col, f"must not be negative, got {_short(s)}"))
        return None
    if maximum is not None and v > maximum:
        problems.append(Problem(rid, col, f"must be at most {maximum:,.0f}{unit}, got {_short(s)}"))
        return None
    return v


def _short(text: str, limit: int = 24) -> str:
    """A value as quoted in a message: long ones cut."""
    return text if len(text) <= limit else text[:limit] + f"... ({len(text):,} characters)"


def _binary(text: str, rid: str, col: str, problems: list) -> int | None:
    s = text.strip()
    if s in ("0", "0.0"):
        return 0
    if s in ("1", "1.0"):
        return 1
    problems.append(Problem(rid, col, f"must be 0 or 1, got {s!r}" if s else "the value is empty; 0 or 1 is needed"))
    return None


def _ergonomic(text: str, rid: str, problems: list) -> float | None:
    s = text.strip()
    if s.lower() in ERGONOMIC_LEVELS:
        return ERGONOMIC_LEVELS[s.lower()]
    try:
        v = float(s)
    except ValueError:
        v = None
    if v in (0.0, 0.5, 1.0):
        return float(v)
    problems.append(Problem(rid, "ergonomic_risk", f"must be Low, Medium or High (or 0, 0.5, 1), got {s!r}"))
    return None


def _id_list(text: str, rid: str, col: str, known: set, problems: list) -> tuple[str, ...]:
    out: dict[str, None] = {}
    unknown: dict[str, None] = {}
    for part in text.split(";"):
        ref = part.strip()
        if not ref:
            continue
        if ref not in known:
            unknown[ref] = None
        elif ref == rid:
            if rid not in out:
                problems.append(Problem(rid, col, "a component cannot refer to itself"))
            out[rid] = None
        else:
            out[ref] = None
    named = list(unknown)[:MAX_UNKNOWN_LISTED]
    problems.extend(Problem(rid, col, f"unknown id {_short(ref)!r}") for ref in named)
    if len(unknown) > len(named):
        problems.append(Problem(rid, col, f"... and {len(unknown) - len(named):,} more unknown ids"))
    out.pop(rid, None)
    return tuple(out)
