"""Tests of hrc_core.ergonomics.assessment: a task's level, the worked example
(thesis Tables 6.4, 6.5), threads, the cycle time."""
from __future__ import annotations

import math
import pickle

import pytest

from ergonomics_helpers import PART_ORDER, angle_record, fan_csv, where
from hrc_core import ergonomics as E


def test_task_level_is_the_worst_part():
    rows = E.rows_from_records([
        angle_record("calm"),
        angle_record("arm up", right_shoulder_x=120, right_shoulder_y=30, right_shoulder_load=50),
        angle_record("bent", left_elbow_x=30, left_elbow_y=5),
    ])
    result = E.assess(rows, 60)
    assert E.task_levels(result) == {"calm": "Low", "arm up": "High", "bent": "Medium"}
    assert result.tasks[1].parts["left_shoulder"].risk == "Low"


def test_worked_example_tables_6_4_and_6_5():
    result = E.assess(E.read_angles_csv(fan_csv()), 35)
    cells = {t.task: tuple(t.parts[p].cell for p in PART_ORDER) for t in result.tasks}
    assert cells == {
        "1": ((2, 0), (1, 1), (1, 1), (1, 1)),
        "2": ((1, 1), (2, 1), (2, 1), (2, 1)),
        "3": ((3, 2), (2, 1), (1, 0), (2, 1)),
        "4": ((2, 0), (2, 1), (3, 1), (2, 1)),
        "5": ((2, 1), (2, 1), (3, 1), (2, 1)),
    }
    posture = {t.task: "".join(t.parts[p].posture[0] for p in PART_ORDER) for t in result.tasks}
    assert posture == {"1": "LMLM", "2": "LHMH", "3": "HHLH", "4": "LHMH", "5": "MHMH"}
    after = {t.task: "".join(t.parts[p].risk[0] for p in PART_ORDER) for t in result.tasks}
    assert after == {"1": "LMLL", "2": "LHLM", "3": "MHLM", "4": "MMHH", "5": "LMLH"}
    assert E.task_levels(result) == {"1": "Medium", "2": "High", "3": "High", "4": "High", "5": "High"}
    rules = {p: result.cumulative[p].rule for p in PART_ORDER}
    # Thesis: Rule 2, Rule 1, Rule 4, Rule 3. The left elbow's Rule 1 cannot
    # be had together with the right elbow's Rule 3 (see below and the docs).
    assert rules == {"left_shoulder": 2, "left_elbow": 3, "right_shoulder": 4, "right_elbow": 3}
    assert [result.cumulative[p].level for p in PART_ORDER] == ["Low", "High", "Minor", "High"]
    assert result.cumulative["left_shoulder"].idle == pytest.approx(0.21)
    assert pickle.loads(pickle.dumps(result)) == result    # a page may cache it


def test_worked_example_left_elbow_rule_1_is_out_of_reach():
    # Left elbow, task 2 and right elbow, task 4 share the cell (2 & 1) and
    # the load (20 %): whatever the cell's colour, their risks are equal. The
    # right elbow's Rule 3 needs its task 4 High; then the left elbow has a
    # High task of 20 % of the cycle, and Rule 1 (no High task) cannot hold.
    result = E.assess(E.read_angles_csv(fan_csv()), 35)
    by_task = {t.task: t for t in result.tasks}
    left, right = by_task["2"].parts["left_elbow"], by_task["4"].parts["right_elbow"]
    assert (left.cell, left.load) == (right.cell, right.load) == ((2, 1), 20)
    assert left.after_load == right.after_load
    assert right.risk == "High" and result.cumulative["right_elbow"].rule == 3


def test_assess_is_safe_across_threads():
    from concurrent.futures import ThreadPoolExecutor

    rows = E.read_angles_csv(fan_csv())
    expected = E.risks_csv(E.assess(rows, 35))
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda _: E.risks_csv(E.assess(rows, 35)), range(8)))
    assert results == [expected] * 8


def test_assess_refuses_a_bad_cycle_time():
    rows = E.rows_from_records([angle_record("a", 10), angle_record("b", 10)])
    for cycle in (0, -5, math.nan, math.inf):
        with pytest.raises(E.ErgonomicsError) as info:
            E.assess(rows, cycle)
        assert where(info.value.problems) == {("", "cycle_time")}
    with pytest.raises(E.ErgonomicsError) as info:
        E.assess(rows, 15)                       # tasks take 20 s
    assert where(info.value.problems) == {("", "duration")}
    with pytest.raises(E.ErgonomicsError):
        E.assess([], 10)
