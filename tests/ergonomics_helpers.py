"""Shared by the ergonomics tests: angle records, CSV bytes, problem look-ups, the thesis's worked example."""
from __future__ import annotations

import pytest

from hrc_core import ergonomics as E
from hrc_core.errors import InputError, Problem

NEUTRAL = {"x": 10, "y": 0, "load": 5}  # a Low posture under a Low load


def angle_record(task: str, duration: float = 5, **cells: object) -> dict[str, object]:
    """An angles-CSV record, neutral except for the given cells."""
    rec: dict[str, object] = {"task": task, "duration": duration}
    for part in E.PARTS:
        for field, value in NEUTRAL.items():
            rec[f"{part}_{field}"] = 80 if part.endswith("elbow") and field == "x" else value
    rec.update(cells)
    return rec


def csv_bytes(records: list[dict[str, object]], columns: list[str] | None = None) -> bytes:
    columns = columns or list(E.ANGLE_COLUMNS)
    lines = [",".join(columns)]
    lines += [",".join(str(r.get(c, "")) for c in columns) for r in records]
    return ("\n".join(lines) + "\n").encode("utf-8")


def problems_of(data: bytes, reader=E.read_angles_csv) -> list[Problem]:
    with pytest.raises(E.ErgonomicsError) as info:
        reader(data)
    assert isinstance(info.value, InputError)
    assert info.value.problems, "an error must list its problems"
    return info.value.problems


def where(problems: list[Problem]) -> set[tuple[str, str]]:
    return {(p.id, p.column) for p in problems}


# task: (LS x, LS y, LE x, LE y, RS x, RS y, RE x, RE y), Table 6.4
TABLE_6_4 = {
    "1": (22, -3, 69, -26, 18, 1, 64, -33),
    "2": (14, 13, 49, -10, 37, 12, 55, -6),
    "3": (67, 22, 21, -15, 16, -6, 47, -11),
    "4": (25, -10, 36, -26, 73, 19, 8, -36),
    "5": (34, 3, 48, 1, 61, 17, 30, -40),
}


# task: (LS, LE, RS, RE load %MVC, time / CT %), Table 6.5
TABLE_6_5 = {
    "1": (15, 19, 17, 10, 11),
    "2": (18, 20, 10, 12, 20),
    "3": (10, 25, 25, 15, 17),
    "4": (42, 9, 42, 20, 17),
    "5": (12, 10, 14, 16, 14),
}


PART_ORDER = ("left_shoulder", "left_elbow", "right_shoulder", "right_elbow")


def fan_csv() -> bytes:
    records = []
    for task, angles in TABLE_6_4.items():
        *loads, share = TABLE_6_5[task]
        rec: dict[str, object] = {"task": task, "duration": round(share * 35 / 100, 4)}
        for i, part in enumerate(PART_ORDER):
            rec[f"{part}_x"], rec[f"{part}_y"] = angles[2 * i], angles[2 * i + 1]
            rec[f"{part}_load"] = f"{loads[i]}%"
        records.append(rec)
    return csv_bytes(records)
