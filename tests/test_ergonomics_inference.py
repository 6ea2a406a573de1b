"""Tests of hrc_core.ergonomics.inference: table 6.3 by fuzzy inference, and the five cumulative
rules of §6.4.1."""
from __future__ import annotations

import math

import pytest

from ergonomics_helpers import angle_record
from hrc_core import ergonomics as E


TABLE_6_3 = {  # posture -> result for load Low, Medium, High (thesis Table 6.3)
    "Low": ["Low", "Low", "Medium"],
    "Medium": ["Low", "Medium", "High"],
    "High": ["Medium", "High", "High"],
}


def test_fuzzy_reproduces_table_6_3_away_from_thresholds():
    for posture, expected in TABLE_6_3.items():
        for load, level in zip((5, 27.5, 70), expected):
            result = E.after_load(posture, load)
            assert result.level == level == E.crisp_after_load(posture, load)
            assert result.degrees[level] == pytest.approx(1.0)
            assert result.score == pytest.approx(E.LEVEL_VALUES[level], abs=0.17)


@pytest.mark.parametrize("posture", E.LEVELS)
@pytest.mark.parametrize("load", [10, 14.5, 15, 15.5, 20, 35, 39.5, 40, 40.5, 45])
def test_fuzzy_class_equals_crisp_table_at_the_thresholds(posture, load):
    assert E.after_load(posture, load).level == E.crisp_after_load(posture, load)


def test_fuzzy_degrees_blend_near_a_threshold():
    at = E.after_load("Medium", 15)            # Low and Medium load, half each
    assert at.degrees == pytest.approx({"Low": 0.5, "Medium": 0.5, "High": 0.0})
    assert at.level == "Low"                   # the table's "<= 15 %"
    near = E.after_load("Medium", 17.5)
    assert near.degrees == pytest.approx({"Low": 0.25, "Medium": 0.75, "High": 0.0})
    high = E.after_load("High", 42)
    assert high.degrees == pytest.approx({"Low": 0.0, "Medium": 0.0, "High": 1.0})
    for posture in E.LEVELS:
        for load in (12, 38):
            assert sum(E.after_load(posture, load).degrees.values()) == pytest.approx(1.0)


@pytest.mark.parametrize("posture", E.LEVELS)
def test_fuzzy_score_grows_with_load(posture):
    scores = [E.after_load(posture, load).score for load in (0, 12, 15, 18, 27, 37, 40, 43, 80)]
    assert all(a <= b + 1e-9 for a, b in zip(scores, scores[1:])), scores
    assert scores[-1] > scores[0] + 0.3


def test_after_load_refuses_an_unknown_posture():
    with pytest.raises(ValueError):
        E.after_load("Severe", 10)
    with pytest.raises(ValueError):
        E.after_load_many(["Low"], [10, 20])


def test_after_load_many_equals_one_by_one():
    postures, loads = ["Low", "High", "Medium", "Medium"], [42, 12, 15, 33.3]
    assert E.after_load_many(postures, loads) == [E.after_load(p, x) for p, x in zip(postures, loads)]
    assert E.after_load_many([], []) == []


@pytest.mark.parametrize("high, medium, low, rule, level", [
    (0.0, 0.8, 0.2, 1, "Medium"),   # no high, medium > 50 %
    (0.0, 0.1, 0.9, 2, "Low"),      # no high, low > 50 %
    (0.4, 0.3, 0.3, 3, "High"),     # high > 20 %
    (0.1, 0.1, 0.8, 4, "Minor"),    # 0 < high <= 20 %, low > 50 %
    (0.1, 0.7, 0.2, 5, "Medium"),   # 0 < high <= 20 %, low < 50 %
])
def test_each_cumulative_rule(high, medium, low, rule, level):
    result = E.cumulative_risk(high, medium, low)
    assert (result.rule, result.level) == (rule, level)
    assert result.firing[rule - 1] == pytest.approx(1.0)
    assert sum(result.firing) == pytest.approx(1.0)


def test_cumulative_thresholds_belong_to_the_lower_rule():
    at = E.cumulative_risk(0.2, 0.0, 0.8)       # "exceeds 20 %" is strict
    assert at.firing[2] == pytest.approx(0.5) and at.firing[3] == pytest.approx(0.5)
    assert (at.rule, at.level) == (4, "Minor")
    assert E.cumulative_risk(0.25, 0.0, 0.75).rule == 3
    assert E.cumulative_risk(0.21, 0.0, 0.79).rule == 3
    assert E.cumulative_risk(0.1, 0.4, 0.5).rule == 4   # low exactly half
    assert E.cumulative_risk(0.0, 0.5, 0.5).rule == 2   # medium and low tie
    assert E.cumulative_risk(0.0, 0.55, 0.45).rule == 1
    assert E.cumulative_risk(0.005, 0.0, 0.995).rule == 2  # a trace of high risk
    assert E.cumulative_risk(0.03, 0.0, 0.97).rule == 4    # 1 s of a 35 s cycle is more


def test_unaccounted_share_is_idle_and_counts_as_low():
    result = E.cumulative_risk(0.0, 0.1, 0.0)
    assert result.idle == pytest.approx(0.9) and (result.rule, result.level) == (2, "Low")
    for bad in ((0.5, 0.6, 0.0), (-0.1, 0.2, 0.2), (math.nan, 0.0, 0.0)):
        with pytest.raises(ValueError):
            E.cumulative_risk(*bad)


def test_idle_time_counts_as_low():
    # one Medium-risk task for 10 % of the cycle: 90 % idle, so rule 2.
    rows = E.rows_from_records([angle_record("t", 3.5, left_elbow_x=30, left_elbow_y=5)])
    result = E.assess(rows, 35)
    left_elbow = result.cumulative["left_elbow"]
    assert result.tasks[0].parts["left_elbow"].risk == "Medium"
    assert left_elbow.medium == pytest.approx(0.1) and left_elbow.idle == pytest.approx(0.9)
    assert (left_elbow.rule, left_elbow.level, left_elbow.colour) == (2, "Low", "green")
