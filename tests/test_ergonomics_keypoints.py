"""Tests of hrc_core.ergonomics.keypoints: keypoints and eq. 6.1: angles from three cameras, the
keypoint CSV and its bad input."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ergonomics_helpers import csv_bytes, problems_of, where
from hrc_core import ergonomics as E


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
