"""Tests of hrc_core.ergonomics.names: the body parts, the risk levels and their numbers (SPEC §1), the
cumulative levels and their colours (thesis §6.4.1), the angles CSV's columns, the error of bad input."""
from __future__ import annotations

from typing import get_args

import pytest

from conftest import MINI_ROWS, HEADER
from ergonomics_helpers import PART_ORDER, angle_record, csv_bytes, problems_of, where
from hrc_core import ergonomics as E
from hrc_core.ergonomics import names as N
from hrc_core.errors import InputError, Problem
from hrc_core.product import parse_product


# ---------------------------------------------------------------- body parts
def test_the_parts_are_each_side_s_shoulder_and_elbow_in_table_6_4_s_order():
    assert N.SIDES == ("left", "right")
    assert N.PARTS == tuple(f"{side}_{joint}" for side in N.SIDES for joint in ("shoulder", "elbow"))
    assert N.PARTS == PART_ORDER               # LS, LE, RS, RE: the columns of Tables 6.4 and 6.5


# ---------------------------------------------------------------- levels
def test_the_levels_go_from_least_to_most_severe_with_spec_values():
    assert N.LEVELS == ("Low", "Medium", "High")
    assert get_args(N.Level) == N.LEVELS
    assert N.LEVEL_VALUES == {"Low": 0.0, "Medium": 0.5, "High": 1.0}       # SPEC §1, thesis §5.5.1
    values = [N.LEVEL_VALUES[level] for level in N.LEVELS]
    assert values == sorted(values) and len(set(values)) == 3


def test_level_values_are_the_numbers_a_product_reads_for_ergonomic_risk(mini_bytes):
    product = parse_product(mini_bytes)
    column = HEADER.index("ergonomic_risk")
    labels = {row[0]: row[column] for row in MINI_ROWS}
    assert set(labels.values()) == set(N.LEVELS)                     # the fixture has every level
    for c in product.components:
        assert c.ergonomic_risk == N.LEVEL_VALUES[labels[str(c.id)]]


def test_the_cumulative_levels_and_their_traffic_lights():
    assert N.CUMULATIVE_LEVELS == ("Low", "Minor", "Medium", "High")          # §6.4.1
    assert get_args(N.CumulativeLevel) == N.CUMULATIVE_LEVELS
    assert set(N.CUMULATIVE_COLOURS) == set(N.CUMULATIVE_LEVELS)
    assert [N.CUMULATIVE_COLOURS[level] for level in N.CUMULATIVE_LEVELS] == ["green", "yellow", "orange", "red"]


def test_every_rule_of_the_cumulative_system_gives_a_cumulative_level():
    assert set(E.RULE_LEVELS) == {1, 2, 3, 4, 5}
    assert set(E.RULE_LEVELS.values()) == set(N.CUMULATIVE_LEVELS)


# ---------------------------------------------------------------- the angles CSV's columns
def test_the_angle_columns_are_task_duration_then_x_y_load_per_part():
    expected = ["task", "duration"]
    for part in N.PARTS:
        expected += [f"{part}_x", f"{part}_y", f"{part}_load"]
    assert list(N.ANGLE_COLUMNS) == expected
    assert len(N.ANGLE_COLUMNS) == 2 + 3 * 4 == len(set(N.ANGLE_COLUMNS))


def test_a_file_with_exactly_the_angle_columns_is_read_into_the_parts():
    rec = angle_record("lift", 4, right_elbow_x=95, right_elbow_y=10, right_elbow_load=30)
    (row,) = E.read_angles_csv(csv_bytes([rec], list(N.ANGLE_COLUMNS)))
    assert (row.task, row.duration) == ("lift", 4)
    assert set(row.parts) == set(N.PARTS)
    for part in N.PARTS:
        assert (row.parts[part].x, row.parts[part].y, row.parts[part].load) == (
            rec[f"{part}_x"], rec[f"{part}_y"], rec[f"{part}_load"])


@pytest.mark.parametrize("column", N.ANGLE_COLUMNS)
def test_each_angle_column_is_required_and_named_when_missing(column):
    columns = [c for c in N.ANGLE_COLUMNS if c != column]
    problems = problems_of(csv_bytes([angle_record("a")], columns))
    assert ("", column) in where(problems)
    (missing,) = [p for p in problems if p.column == column]
    assert "missing" in missing.message


# ---------------------------------------------------------------- the error
def test_the_error_is_an_input_error_naming_row_and_column():
    problems = [Problem("lift", "duration", "must be >= 0"), Problem("row 3", "", "2 values")]
    err = N.ErgonomicsError(problems)
    assert isinstance(err, InputError) and isinstance(err, ValueError)
    assert err.problems == problems
    assert str(err).splitlines() == ["bad input: 2 problem(s)", "  - row id 'lift', column 'duration': must be >= 0",
                                     "  - row 3: 2 values"]
    assert E.ErgonomicsError is N.ErgonomicsError


def test_bad_angles_are_refused_with_the_ergonomics_error():
    # problems_of checks that the reader raises ErgonomicsError, listing its problems
    problems = problems_of(csv_bytes([angle_record("a"), angle_record("b", left_shoulder_load=150)]))
    assert where(problems) == {("b", "left_shoulder_load")}
