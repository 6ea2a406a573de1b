"""Reading the angles CSV, and the CSV table reader the keypoint reader shares.

Every problem names its row (or task) and its column.
"""
from __future__ import annotations

import math
import numbers
from typing import Iterable, Mapping, Sequence

from hrc_core.csvio import CsvError, read_table
from hrc_core.errors import Problem

from .names import ANGLE_COLUMNS, PARTS, ErgonomicsError
from .records import PartInput, TaskRow

ANGLES_MAX_BYTES = 1_048_576      # 1 MiB: thousands of tasks fit
ANGLES_MAX_ROWS = 5_000           # tasks (a product has tens)
KEYPOINTS_MAX_BYTES = 33_554_432  # 32 MiB: about 80,000 frames of 3-D points
KEYPOINTS_MAX_ROWS = 100_000      # frames: 55 min of video at 30 fps
MAX_TASK_NAME = 200               # characters
MAX_COLUMNS = 1_000               # columns of either file (a keypoints file has about 60)


def _table(data: bytes | str, max_bytes: int, max_rows: int, title: str
           ) -> tuple[list[str], list[tuple[int, dict[str, str]]], list[Problem]]:
    """Decode and split a CSV file: header, numbered records, row problems.

    Problems with the file as a whole raise at once; problems with a row's
    shape are returned with the others so that all are reported together.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    try:
        header, body = read_table(data, max_bytes=max_bytes, max_rows=max_rows, max_columns=MAX_COLUMNS,
                                  strict=True)
    except CsvError as exc:
        raise ErgonomicsError(exc.problems, title) from None
    records: list[tuple[int, dict[str, str]]] = []
    problems: list[Problem] = []
    for n, fields in enumerate(body, start=1):
        if len(fields) != len(header):
            problems.append(Problem(f"row {n}", "",
                                    f"{len(fields)} values, but the header has {len(header)} columns"))
            records.append((n, {}))
            continue
        records.append((n, {h: f.strip() for h, f in zip(header, fields)}))
    seen: set[str] = set()
    for name in header:
        if name in seen:
            problems.insert(0, Problem("", name, "the column appears more than once"))
        seen.add(name)
    if not records:
        problems.insert(0, Problem("", "", "the file has a header but no rows"))
    if len(header) == 1 and (";" in header[0] or "\t" in header[0]):
        problems.insert(0, Problem("", "", "not a comma-separated file: separate the columns with ','"))
    return header, records, problems


def _missing_columns(header: Sequence[str], required: Iterable[str]) -> list[Problem]:
    lower = {h.lower(): h for h in header}
    problems = []
    for name in required:
        if name not in header:
            hint = f" (found {lower[name]!r}: names are lower case)" if name in lower else ""
            problems.append(Problem("", name, f"the column is missing{hint}"))
    return problems


def _number(value: object, *, percent: bool = False) -> tuple[float | None, str | None]:
    """A finite number from a cell, or (None, reason)."""
    if isinstance(value, bool):
        return None, f"not a number: {value!r}"
    if isinstance(value, numbers.Real):
        number = float(value)
    else:
        text = "" if value is None else str(value).strip()
        if percent and text.endswith("%"):
            text = text[:-1].strip()
        if not text:
            return None, "empty: a number is needed"
        try:
            number = float(text)
        except ValueError:
            return None, f"not a number: {text!r}"
    if not math.isfinite(number):
        return None, f"must be a finite number, not {value!r}"
    return number, None


def _task_name(value: object) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return str(value).strip()


def rows_from_records(records: Iterable[Mapping[str, object]],
                      columns: Sequence[str] | None = None) -> list[TaskRow]:
    """Validated task rows from dicts (e.g. ``DataFrame.to_dict("records")``).

    Values may be numbers or text. Raises :class:`ErgonomicsError` listing
    every problem. ``columns`` is the header; by default the first record's keys.
    """
    numbered = list(enumerate(records, start=1))
    if columns is None:
        columns = list(numbered[0][1].keys()) if numbered else []
    problems = _missing_columns(columns, ANGLE_COLUMNS) if numbered else [
        Problem("", "", "there are no tasks")]
    rows, row_problems = _angle_rows(numbered, set(columns))
    problems += row_problems
    if problems:
        raise ErgonomicsError(problems, "bad angles")
    return rows


def _angle_rows(records: Sequence[tuple[int, Mapping[str, object]]], present: set[str]
                ) -> tuple[list[TaskRow], list[Problem]]:
    rows: list[TaskRow] = []
    problems: list[Problem] = []
    first_row: dict[str, int] = {}
    for n, rec in records:
        if not rec:
            continue  # a row of the wrong shape, already reported
        name = _task_name(rec.get("task")) if "task" in present else ""
        ident = name if name and "task" in present else f"row {n}"
        bad = False
        if "task" in present:
            if not name:
                problems.append(Problem(ident, "task", "empty: every task needs a name"))
                bad = True
            elif len(name) > MAX_TASK_NAME:
                problems.append(Problem(f"row {n}", "task", f"longer than {MAX_TASK_NAME} characters"))
                bad = True
            elif name in first_row:
                problems.append(Problem(ident, "task",
                                        f"duplicate task name (first at row {first_row[name]})"))
                bad = True
            else:
                first_row[name] = n
        values, number_problems = _read_numbers(rec, ANGLE_COLUMNS[1:], present, ident,
                                                ranged=ANGLE_COLUMNS)
        problems += number_problems
        bad = bad or len(values) < len(ANGLE_COLUMNS) - 1
        if not bad:
            parts = {p: PartInput(values[f"{p}_x"], values[f"{p}_y"], values[f"{p}_load"])
                     for p in PARTS}
            rows.append(TaskRow(name, values["duration"], parts))
    return rows, problems


def _read_numbers(rec: Mapping[str, object], columns: Iterable[str], present: set[str],
                  ident: str, ranged: Iterable[str]) -> tuple[dict[str, float], list[Problem]]:
    """The numbers of ``columns`` present in a record, and their problems;
    columns in ``ranged`` are also checked against their range."""
    ranged = set(ranged)
    values: dict[str, float] = {}
    problems: list[Problem] = []
    for column in columns:
        if column not in present:
            continue  # reported once as a missing column
        number, why = _number(rec.get(column), percent=column.endswith("_load"))
        if why is None and column in ranged:
            why = _range_problem(column, number)
        if why is not None:
            problems.append(Problem(ident, column, why))
        else:
            values[column] = number
    return values, problems


def _range_problem(column: str, value: float) -> str | None:
    if column == "duration" and value < 0:
        return f"a duration cannot be negative ({value:g} s)"
    if column.endswith("_load") and not 0 <= value <= 100:
        return f"a load is a percentage of MVC between 0 and 100, not {value:g}"
    if column.endswith(("_x", "_y")) and not -180 <= value <= 180:
        return f"an angle must be between -180 and 180 degrees, not {value:g}"
    return None


def read_angles_csv(data: bytes) -> list[TaskRow]:
    """Read and validate an angles CSV (columns :data:`ANGLE_COLUMNS`).

    One row per task: ``task`` (unique name), ``duration`` (s, >= 0), and per
    body part ``<part>_x``, ``<part>_y`` (degrees, -180..180) and
    ``<part>_load`` (%MVC, 0..100; a trailing % is allowed). Extra columns
    are ignored. At most :data:`ANGLES_MAX_BYTES` bytes and
    :data:`ANGLES_MAX_ROWS` rows. Raises :class:`ErgonomicsError` listing
    every problem, each naming the task (or "row N") and the column.
    """
    header, records, problems = _table(data, ANGLES_MAX_BYTES, ANGLES_MAX_ROWS, "bad angles file")
    problems += _missing_columns(header, ANGLE_COLUMNS)
    rows, row_problems = _angle_rows(records, set(header))
    problems += row_problems
    if problems:
        raise ErgonomicsError(problems, "bad angles file")
    return rows
