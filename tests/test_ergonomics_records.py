"""Tests of hrc_core.ergonomics.records: the records the assessment reads (TaskRow) and returns
(Assessment), their derived properties and what their docstrings promise of an assessment."""
from __future__ import annotations

import dataclasses
import pickle

import pytest

from ergonomics_helpers import TABLE_6_5, angle_record, fan_csv
from hrc_core import ergonomics as E
from hrc_core.ergonomics.records import (AfterLoad, Assessment, CumulativeRisk, PartInput, PartRisk, TaskRisk,
                                         TaskRow)

CYCLE = 35  # seconds: the worked example's cycle time (Tables 6.4, 6.5)


@pytest.fixture(scope="module")
def worked_example() -> Assessment:
    return E.assess(E.read_angles_csv(fan_csv()), CYCLE)


def part_risk(posture="Low", load_class="Low", after="Low") -> PartRisk:
    degrees = {level: float(level == after) for level in E.LEVELS}
    return PartRisk("left_elbow", 80, 0, 5, (1, 0), posture, load_class,
                    AfterLoad(after, degrees, E.LEVEL_VALUES[after]))


def cumulative(level) -> CumulativeRisk:
    return CumulativeRisk(0.0, 0.0, 1.0, 0.0, 2, level, (0.0, 1.0, 0.0, 0.0, 0.0), 0.1)


# ---------------------------------------------------------------- the records themselves
def test_records_are_frozen():
    p = PartInput(10, 0, 5)
    row = TaskRow("t", 5, {"left_elbow": p})
    for record, field in ((p, "load"), (row, "duration"), (part_risk(), "posture"), (cumulative("Low"), "level")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(record, field, 1)


def test_records_compare_by_value():
    assert PartInput(10, 0, 5) == PartInput(10.0, 0.0, 5.0)
    assert TaskRow("t", 5, {"x": PartInput(1, 2, 3)}) == TaskRow("t", 5, {"x": PartInput(1, 2, 3)})
    assert TaskRow("t", 5, {"x": PartInput(1, 2, 3)}) != TaskRow("t", 6, {"x": PartInput(1, 2, 3)})


@pytest.mark.parametrize("posture, load_class, after", [("High", "Low", "Medium"), ("Low", "High", "High"),
                                                        ("Medium", "Medium", "Low")])
def test_a_part_s_risk_is_its_risk_after_load_not_its_posture(posture, load_class, after):
    assert part_risk(posture, load_class, after).risk == after


@pytest.mark.parametrize("level, colour", [("Low", "green"), ("Minor", "yellow"), ("Medium", "orange"),
                                           ("High", "red")])
def test_the_colour_of_a_cumulative_level(level, colour):
    assert cumulative(level).colour == colour


def test_an_unknown_cumulative_level_has_no_colour():
    with pytest.raises(KeyError, match="Severe"):
        cumulative("Severe").colour


# ---------------------------------------------------------------- what an assessment holds
def test_the_assessment_keeps_the_cycle_the_tasks_in_order_and_every_part(worked_example):
    assert worked_example.cycle_time == CYCLE
    assert [t.task for t in worked_example.tasks] == list(TABLE_6_5)
    assert all(isinstance(t, TaskRisk) for t in worked_example.tasks)
    assert all(set(t.parts) == set(E.PARTS) for t in worked_example.tasks)
    assert set(worked_example.cumulative) == set(E.PARTS)
    assert pickle.loads(pickle.dumps(worked_example)) == worked_example


def test_a_task_s_share_is_its_duration_over_the_cycle(worked_example):
    for t in worked_example.tasks:
        assert t.duration == pytest.approx(TABLE_6_5[t.task][-1] * CYCLE / 100)     # Table 6.5's time / CT %
        assert t.share == pytest.approx(t.duration / CYCLE)


def test_a_task_s_level_is_its_worst_part_s(worked_example):
    for t in worked_example.tasks:
        worst = max((p.risk for p in t.parts.values()), key=E.LEVELS.index)
        assert t.level == worst


def test_a_part_risk_keeps_its_inputs_and_table_6_3(worked_example):
    for t in worked_example.tasks:
        loads = dict(zip(E.PARTS, TABLE_6_5[t.task][:4]))
        for name, p in t.parts.items():
            assert p.part == name and p.load == loads[name]
            assert p.load_class == E.load_class(p.load)
            a = p.after_load
            assert a.level == E.crisp_after_load(p.posture, p.load)          # equal to the crisp Table 6.3
            assert set(a.degrees) == set(E.LEVELS) and sum(a.degrees.values()) == pytest.approx(1)
            assert 0 <= a.score <= 1


def test_cumulative_shares_are_of_the_cycle_and_weighted_by_the_degrees(worked_example):
    busy = sum(t.share for t in worked_example.tasks)
    for part, c in worked_example.cumulative.items():
        for level, share in (("High", c.high), ("Medium", c.medium), ("Low", c.low)):
            assert share == pytest.approx(sum(t.share * t.parts[part].after_load.degrees[level]
                                              for t in worked_example.tasks))
        assert c.idle == pytest.approx(1 - busy)                             # the cycle in no task
        assert c.high + c.medium + c.low + c.idle == pytest.approx(1)


def test_the_rule_is_the_strongest_of_the_five(worked_example):
    for c in worked_example.cumulative.values():
        assert len(c.firing) == 5 and c.rule in range(1, 6)
        assert c.firing[c.rule - 1] == pytest.approx(max(c.firing))
        assert c.level == E.RULE_LEVELS[c.rule] and c.level in E.CUMULATIVE_LEVELS
        assert c.colour == E.CUMULATIVE_COLOURS[c.level]


def test_an_idle_cycle_is_low_and_green():
    # one neutral task of 1 s in a cycle of 100 s: 99 % idle, which counts as low-risk time
    rows = E.rows_from_records([angle_record("calm", 1)])
    result = E.assess(rows, 100)
    (task,) = result.tasks
    assert task.share == pytest.approx(0.01) and task.level == "Low"
    for c in result.cumulative.values():
        assert c.idle == pytest.approx(0.99) and c.high == 0
        assert (c.level, c.colour) == ("Low", "green")
