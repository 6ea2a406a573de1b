"""Tests of hrc_core.ergonomics.tables: crisp Tables 6.1 and 6.2 (every boundary) and the load
classes of Table 6.3."""
from __future__ import annotations

import pytest

from hrc_core import ergonomics as E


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
