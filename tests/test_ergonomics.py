"""Tests of hrc_core.ergonomics: tables 6.1-6.3, the rules of §6.4.1, the
worked example (Tables 6.4, 6.5), eq. 6.1 on keypoints, and bad input."""
from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from hrc_core import ergonomics as E
from hrc_core.errors import InputError, Problem

# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# Table 6.1 (upper arm) and 6.2 (lower arm): every boundary
# --------------------------------------------------------------------------

D = 1e-6


@pytest.mark.parametrize("x, score", [
    (-90, 2), (-20 - D, 2), (-20, 1), (-D, 1), (0, 1), (D, 1), (20, 1), (20 + D, 2),
    (45, 2), (45 + D, 3), (90, 3), (90 + D, 4), (180, 4)])
def test_shoulder_x_scores(x, score):
    assert E.shoulder_cell(x, 0)[0] == score


@pytest.mark.parametrize("y, score", [
    (-45, 0), (0, 0), (D, 1), (20, 1), (20 + D, 2), (45, 2), (45 + D, 3), (90, 3), (90 + D, 4)])
def test_shoulder_y_scores(y, score):
    assert E.shoulder_cell(0, y)[1] == score


@pytest.mark.parametrize("x, score", [
    (0, 2), (60 - D, 2), (60, 1), (80, 1), (100, 1), (100 + D, 2), (170, 2)])
def test_elbow_x_scores(x, score):
    assert E.elbow_cell(x, 0)[0] == score


@pytest.mark.parametrize("y, score", [(-D, 1), (0, 0), (D, 1), (-40, 1)])
def test_elbow_y_scores(y, score):
    assert E.elbow_cell(80, y)[1] == score


SHOULDER_GRID = {  # x score -> levels of y score 0..4
    1: ["Low", "Low", "Medium", "Medium", "High"],
    2: ["Low", "Medium", "Medium", "High", "High"],
    3: ["Medium", "Medium", "High", "High", "High"],
    4: ["Medium", "High", "High", "High", "High"],
}


def test_posture_levels_of_every_cell():
    for xs, levels in SHOULDER_GRID.items():
        for ys, level in enumerate(levels):
            assert E.posture_level("left_shoulder", (xs, ys)) == level, (xs, ys)
    assert E.posture_level("right_elbow", (1, 0)) == "Low"
    assert E.posture_level("right_elbow", (1, 1)) == "Medium"
    assert E.posture_level("right_elbow", (2, 0)) == "Medium"
    assert E.posture_level("right_elbow", (2, 1)) == "High"
    with pytest.raises(ValueError):
        E.posture_level("neck", (1, 0))


@pytest.mark.parametrize("load, level", [
    (0, "Low"), (15, "Low"), (15 + D, "Medium"), (40, "Medium"), (40 + D, "High"), (100, "High")])
def test_load_classes(load, level):
    assert E.load_class(load) == level


# --------------------------------------------------------------------------
# Table 6.3 by fuzzy inference
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# The five cumulative rules (§6.4.1)
# --------------------------------------------------------------------------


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


def test_task_level_is_the_worst_part():
    rows = E.rows_from_records([
        angle_record("calm"),
        angle_record("arm up", right_shoulder_x=120, right_shoulder_y=30, right_shoulder_load=50),
        angle_record("bent", left_elbow_x=30, left_elbow_y=5),
    ])
    result = E.assess(rows, 60)
    assert E.task_levels(result) == {"calm": "Low", "arm up": "High", "bent": "Medium"}
    assert result.tasks[1].parts["left_shoulder"].risk == "Low"


# --------------------------------------------------------------------------
# The worked example: thesis Tables 6.4 and 6.5 (standing fan, CT 35 s)
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# Output CSV
# --------------------------------------------------------------------------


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


def test_rows_from_dataframe_records():
    import pandas as pd

    frame = pd.DataFrame([angle_record("a"), angle_record("b", left_elbow_load=np.float64(30))])
    rows = E.rows_from_records(frame.to_dict("records"))
    assert [r.task for r in rows] == ["a", "b"] and rows[1].parts["left_elbow"].load == 30


# --------------------------------------------------------------------------
# Bad input: one test per kind, each problem naming its row and column
# --------------------------------------------------------------------------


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


# --------------------------------------------------------------------------
# Keypoints and eq. 6.1
# --------------------------------------------------------------------------


def test_eq_6_1():
    assert E.angle_between((1, 0), (0, 1)) == pytest.approx(90)
    assert E.angle_between((1, 0, 0), (1, 0, 1)) == pytest.approx(45)
    assert E.angle_between((1, 1), (-1, -1)) == pytest.approx(180)
    with pytest.raises(ValueError):
        E.angle_between((0, 0), (1, 0))


def _unit(deg: float, forward: float) -> np.ndarray:
    """Image direction at ``deg`` from straight down (image y grows down)."""
    r = math.radians(deg)
    return np.array([forward * math.sin(r), math.cos(r)])


def pose(angles: dict[str, float], z: float | None = None) -> dict[tuple[str, str, str], tuple[float, ...]]:
    """Keypoints of the three views that have the given eight angles."""
    points: dict[tuple[str, str, str], np.ndarray] = {}
    for side in E.SIDES:
        lateral = 1.0 if side == "left" else -1.0         # operator's left on image right
        forward = float(E.DEFAULT_FACING[side])
        for view, sign, axis in ((side, forward, "x"), ("front", lateral, "y")):
            shoulder = np.array([3.0 * lateral if view == "front" else 5.0, 2.0])
            upper = _unit(angles[f"{side}_shoulder_{axis}"], sign)
            elbow = shoulder + 0.3 * upper
            elbow_angle = angles[f"{side}_elbow_{axis}"]
            bend, towards = math.radians(abs(elbow_angle)), sign if elbow_angle >= 0 else -sign
            for turn in (bend, -bend):                    # the forearm turns `towards`
                c, s = math.cos(turn), math.sin(turn)
                fore = np.array([c * upper[0] - s * upper[1], s * upper[0] + c * upper[1]])
                if (fore - fore.dot(upper) * upper)[0] * towards >= 0:
                    break
            points[(view, side, "shoulder")] = shoulder
            points[(view, side, "elbow")] = elbow
            points[(view, side, "wrist")] = elbow + 0.25 * fore
            points[(view, side, "hip")] = shoulder + np.array([0.0, 1.0])
    extra = (z,) if z is not None else ()
    return {key: tuple(float(v) for v in p) + extra for key, p in points.items()}


ANGLES = {"left_shoulder_x": 35, "left_shoulder_y": 12, "left_elbow_x": 80, "left_elbow_y": 15,
          "right_shoulder_x": -25, "right_shoulder_y": 50, "right_elbow_x": 40, "right_elbow_y": -30}


def test_frame_angles_recover_known_angles():
    got = E.frame_angles(pose(ANGLES))
    assert set(got) == set(ANGLES)
    assert got == pytest.approx(ANGLES, abs=1e-6)
    assert got["right_shoulder_x"] < 0 < got["left_shoulder_x"]    # extension is negative
    flipped = E.frame_angles(pose(ANGLES), facing={"left": 1, "right": -1})
    assert flipped["left_shoulder_x"] == pytest.approx(-35) and flipped["right_shoulder_x"] == pytest.approx(25)


def test_front_view_sign_towards_the_body_centre_is_negative():
    points = pose({**ANGLES, "left_shoulder_y": 0})
    elbow = np.array(points[("front", "left", "elbow")])
    points[("front", "left", "elbow")] = tuple(elbow + np.array([-0.1, 0.0]))  # towards the centre
    assert E.frame_angles(points)["left_shoulder_y"] < 0


def keypoint_csv(frames: list[tuple[str, str, dict]], z: bool = False, **override: object) -> bytes:
    axes = ("x", "y", "z") if z else ("x", "y")
    columns = ["task", "frame", "duration"] + [f"{p}_load" for p in E.PARTS] + [
        E.keypoint_column(*key, a) for key in E.KEYPOINTS for a in axes]
    records = []
    for task, frame, points in frames:
        rec: dict[str, object] = {"task": task, "frame": frame, "duration": 4}
        rec.update({f"{p}_load": 10 for p in E.PARTS})
        for key in E.KEYPOINTS:
            for a, value in zip(axes, points[key]):
                rec[E.keypoint_column(*key, a)] = round(float(value), 9)
        records.append(rec)
    for (row, column), value in override.get("cells", {}).items():
        records[row][column] = value
    return csv_bytes(records, columns)


def test_keypoint_csv_to_task_rows_2d_and_3d():
    other = {**ANGLES, "left_elbow_x": 100}
    plan = [("t1", "1", ANGLES), ("t1", "2", other), ("t1", "3", ANGLES), ("t2", "1", other)]
    for z in (None, 0.7):
        data = keypoint_csv([(t, f, pose(a, z)) for t, f, a in plan], z=z is not None)
        frames = E.read_keypoints_csv(data)
        assert len(frames[0].points[("front", "left", "hip")]) == (3 if z else 2)
        rows = E.angles_from_keypoints(frames)
        assert [r.task for r in rows] == ["t1", "t2"]
        assert rows[0].parts["left_elbow"].x == pytest.approx(80, abs=1e-5)   # median of 80, 100, 80
        assert rows[1].parts["left_elbow"].x == pytest.approx(100, abs=1e-5)
        assert rows[0].parts["right_shoulder"].x == pytest.approx(-25, abs=1e-5)
        assert rows[0].duration == 4 and rows[0].parts["left_shoulder"].load == 10
    mean = E.angles_from_keypoints(E.read_keypoints_csv(keypoint_csv(
        [("t", "1", pose(ANGLES)), ("t", "2", pose(other))])), aggregate="mean")
    assert mean[0].parts["left_elbow"].x == pytest.approx(90, abs=1e-5)
    assert E.assess(rows, 10).tasks[0].parts["left_elbow"].cell == (1, 1)


def drop_column(data: bytes, name: str) -> bytes:
    lines = data.decode().splitlines()
    i = lines[0].split(",").index(name)
    kept = [",".join(c for j, c in enumerate(line.split(",")) if j != i) for line in lines]
    return ("\n".join(kept) + "\n").encode()


def test_keypoint_csv_with_one_row_per_task():
    data = drop_column(keypoint_csv([("a", "", pose(ANGLES)), ("b", "", pose(ANGLES))]), "frame")
    rows = E.angles_from_keypoints(E.read_keypoints_csv(data))
    assert [r.task for r in rows] == ["a", "b"]
    assert rows[1].parts["right_elbow"].y == pytest.approx(-30, abs=1e-6)


def test_keypoint_missing_coordinate_column():
    data = drop_column(keypoint_csv([("t", "1", pose(ANGLES))]), "front_right_wrist_y")
    problems = problems_of(data, E.read_keypoints_csv)
    assert where(problems) == {("", "front_right_wrist_y")}


def test_keypoint_z_is_all_or_none():
    data = drop_column(keypoint_csv([("t", "1", pose(ANGLES, 0.5))], z=True), "left_left_wrist_z")
    assert where(problems_of(data, E.read_keypoints_csv)) == {("", "left_left_wrist_z")}


def test_keypoint_non_number_and_inconsistent_load():
    frames = [("t", "1", pose(ANGLES)), ("t", "2", pose(ANGLES)), ("t", "3", pose(ANGLES))]
    data = keypoint_csv(frames, cells={(1, "left_left_hip_x"): "?", (2, "right_elbow_load"): 30})
    problems = problems_of(data, E.read_keypoints_csv)
    assert where(problems) == {("row 2", "left_left_hip_x"), ("row 3", "right_elbow_load")}


def test_keypoint_duplicate_frame():
    data = keypoint_csv([("t", "1", pose(ANGLES)), ("t", "1", pose(ANGLES))])
    assert where(problems_of(data, E.read_keypoints_csv)) == {("row 2", "frame")}


def test_keypoint_coincident_points_make_an_undefined_angle():
    points = pose(ANGLES)
    points[("left", "left", "elbow")] = points[("left", "left", "shoulder")]
    frames = E.read_keypoints_csv(keypoint_csv([("t", "1", pose(ANGLES)), ("t", "2", points)]))
    with pytest.raises(E.ErgonomicsError) as info:
        E.angles_from_keypoints(frames)
    assert {("row 2", "left_shoulder_x"), ("row 2", "left_elbow_x")} <= where(info.value.problems)
    assert all(p.id == "row 2" for p in info.value.problems)
    with pytest.raises(ValueError):
        E.frame_angles(points)
