"""Tests of hrc_core.ergonomics.reading: reading the angles CSV: one test per kind of bad input,
each problem naming its row and column."""
from __future__ import annotations

import numpy as np
import pytest

from ergonomics_helpers import angle_record, csv_bytes, problems_of, where
from hrc_core import ergonomics as E


def test_rows_from_dataframe_records():
    import pandas as pd

    frame = pd.DataFrame([angle_record("a"), angle_record("b", left_elbow_load=np.float64(30))])
    rows = E.rows_from_records(frame.to_dict("records"))
    assert [r.task for r in rows] == ["a", "b"] and rows[1].parts["left_elbow"].load == 30


def test_missing_columns_are_each_named():
    columns = [c for c in E.ANGLE_COLUMNS if c not in ("right_elbow_load", "duration")]
    problems = problems_of(csv_bytes([angle_record("a")], columns))
    assert {("", "right_elbow_load"), ("", "duration")} <= where(problems)


def test_upper_case_column_gets_a_hint():
    columns = ["Task"] + list(E.ANGLE_COLUMNS[1:])
    data = csv_bytes([{**angle_record("a"), "Task": "a"}], columns)
    (problem,) = [p for p in problems_of(data) if p.column == "task"]
    assert "lower case" in problem.message


def test_non_number_names_task_and_column():
    problems = problems_of(csv_bytes([angle_record("a"), angle_record("b", left_elbow_x="abc")]))
    assert where(problems) == {("b", "left_elbow_x")}
    assert "not a number" in problems[0].message


def test_empty_cell_is_not_a_number():
    problems = problems_of(csv_bytes([angle_record("a", right_shoulder_y="")]))
    assert where(problems) == {("a", "right_shoulder_y")}


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf", "Infinity"])
def test_nan_and_inf_are_refused(value):
    problems = problems_of(csv_bytes([angle_record("a", left_shoulder_x=value)]))
    assert where(problems) == {("a", "left_shoulder_x")}
    assert "finite" in problems[0].message


def test_negative_duration_is_refused():
    problems = problems_of(csv_bytes([angle_record("a", duration=-1)]))
    assert where(problems) == {("a", "duration")}


def test_negative_load_is_refused():
    problems = problems_of(csv_bytes([angle_record("a", left_elbow_load=-0.5)]))
    assert where(problems) == {("a", "left_elbow_load")}


def test_load_over_100_is_refused():
    problems = problems_of(csv_bytes([angle_record("a", right_elbow_load="100.5%")]))
    assert where(problems) == {("a", "right_elbow_load")}


def test_angle_out_of_range_is_refused():
    problems = problems_of(csv_bytes([angle_record("a", left_shoulder_y=181)]))
    assert where(problems) == {("a", "left_shoulder_y")}


def test_duplicate_task_names_are_refused():
    problems = problems_of(csv_bytes([angle_record("a"), angle_record("b"), angle_record("a")]))
    assert where(problems) == {("a", "task")}
    assert "row 1" in problems[0].message


def test_empty_task_name_names_the_row():
    problems = problems_of(csv_bytes([angle_record("a"), angle_record("")]))
    assert where(problems) == {("row 2", "task")}


@pytest.mark.parametrize("data", [b"", b"  \n\n", b",,,\n"])
def test_empty_file_is_refused(data):
    (problem,) = problems_of(data)
    assert (problem.id, problem.column) == ("", "") and "empty" in problem.message


def test_header_without_rows_is_refused():
    (problem,) = problems_of(csv_bytes([]))
    assert "no rows" in problem.message


def test_non_utf8_is_refused():
    data = csv_bytes([angle_record("a")]).replace(b"task", "tâsk".encode("latin-1"), 1)
    (problem,) = problems_of(data)
    assert "UTF-8" in problem.message


def test_utf8_bom_is_accepted():
    assert E.read_angles_csv(b"\xef\xbb\xbf" + csv_bytes([angle_record("é")]))[0].task == "é"


@pytest.mark.parametrize("data, words", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "NUL"),
    (b'task,duration\n"a,1\n', "not a CSV"),
    (b'task,duration\n"a"b,1\n', "not a CSV"),
])
def test_not_a_csv_is_refused(data, words):
    (problem,) = problems_of(data)
    assert words in problem.message


def test_semicolon_separated_file_is_refused_with_a_hint():
    data = csv_bytes([angle_record("a")]).replace(b",", b";")
    problems = problems_of(data)
    assert "comma" in problems[0].message


def test_row_of_wrong_length_is_refused():
    data = csv_bytes([angle_record("a")]) + b"b,1,2\n"
    problems = problems_of(data)
    assert where(problems) == {("row 2", "")}


def test_too_large_file_is_refused():
    data = csv_bytes([angle_record("a")]) + b" " * E.ANGLES_MAX_BYTES
    (problem,) = problems_of(data)
    assert "limit" in problem.message and "bytes" in problem.message


def test_too_many_rows_are_refused():
    data = csv_bytes([angle_record(f"t{i}") for i in range(E.ANGLES_MAX_ROWS + 1)])
    (problem,) = problems_of(data)
    assert "rows" in problem.message and f"{E.ANGLES_MAX_ROWS:,}" in problem.message


def test_every_problem_is_listed():
    data = csv_bytes([
        angle_record("a", duration=-2, left_elbow_load=101),
        angle_record("b", right_shoulder_x="x"),
        angle_record("a"),
    ])
    problems = problems_of(data)
    assert where(problems) == {("a", "duration"), ("a", "left_elbow_load"),
                               ("b", "right_shoulder_x"), ("a", "task")}
    assert "4 problem(s)" in str(E.ErgonomicsError(problems))
