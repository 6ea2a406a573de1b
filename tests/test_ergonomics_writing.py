"""Tests of hrc_core.ergonomics.writing: the CSV written: risks, cumulative risks, angles; cells a
spreadsheet will not run."""
from __future__ import annotations

from ergonomics_helpers import angle_record, fan_csv
from hrc_core import ergonomics as E


def test_risks_csv_has_one_row_per_task():
    result = E.assess(E.read_angles_csv(fan_csv()), 35)
    lines = E.risks_csv(result).splitlines()
    assert lines[0].split(",") == list(E.RISK_COLUMNS)
    assert lines[0].endswith("ergonomic_risk") and len(lines) == 6
    assert lines[2] == "2,1 & 1,Low,Low,2 & 1,High,High,2 & 1,Medium,Low,2 & 1,High,Medium,High"
    cumulative = E.cumulative_csv(result).splitlines()
    assert cumulative[0] == ",".join(E.CUMULATIVE_COLUMNS)
    assert cumulative[1].startswith("left_shoulder,0,0.317,0.473,0.21,2,Low,green")


def test_output_cells_are_safe_for_spreadsheets():
    names = ["=SUM(A1)", "+1", "-2", "@cmd", "plain"]
    rows = E.rows_from_records([angle_record(n) for n in names])
    text = E.risks_csv(E.assess(rows, 100))
    firsts = [line.split(",")[0] for line in text.splitlines()[1:]]
    assert firsts == ["'=SUM(A1)", "'+1", "'-2", "'@cmd", "plain"]
    assert E.angles_csv(rows).splitlines()[1].startswith("'=SUM(A1),5,")
    assert E.safe_cell("a=b") == "a=b"


def test_angles_csv_round_trip():
    rows = E.read_angles_csv(fan_csv())
    again = E.read_angles_csv(E.angles_csv(rows).encode())
    assert again == rows
