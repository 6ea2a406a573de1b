"""The shipped case studies load, and their difficulties agree with eq. 4.5 by hand."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core import Cell, load_product


@pytest.mark.parametrize("name,n", [("hard_disk_drive", 15), ("electric_meter", 35), ("template", None)])
def test_case_studies_load(name, n):
    p = load_product(DATA / f"{name}.csv")
    assert n is None or p.n == n
    Cell(p)  # runnable under the default settings


# (file, id, degree in the shipped graph, difficulty worked out by hand from the table row)
HAND = [
    # 4 + 2.4 + 3.5 + 1 + 5 + 1 = 16.9; + 10 * 2 * 2 = 40
    ("hard_disk_drive", "1", 2, 56.9),
    # 4 + 2.4 + 3.5 + 1 + 2 + 1 = 13.9; + 6 * 1.4 * 5 = 42
    ("hard_disk_drive", "7", 5, 55.9),
    # 2 + 2 + 2 + 0 + 1.2 + 2 = 9.2; + 3 * 1.2 * 1 = 3.6
    ("hard_disk_drive", "8", 1, 12.8),
    # 4 + 2.4 + 3.5 + 1 + 2 + 1 = 13.9; + 6 * 1.4 * 3 = 25.2
    ("electric_meter", "1", 3, 39.1),
    # 4 + 4 + 4 + 1 + 1.9 + 2 = 16.9; + 10 * 2 * 1 = 20
    ("electric_meter", "7", 1, 36.9),
    # 2 + 2 + 2 + 0 + 1.2 + 2 = 9.2; + 3 * 1.2 * 1 = 3.6
    ("electric_meter", "8", 1, 12.8),
]


@pytest.mark.parametrize("name,cid,degree,expected", HAND)
def test_difficulty_by_hand(name, cid, degree, expected):
    p = load_product(DATA / f"{name}.csv")
    i = p.index(cid)
    assert p.degrees[i] == degree
    assert p.difficulties()[i] == pytest.approx(expected)


def test_hard_disk_drive_decision_on_components_3_and_4():
    p = load_product(DATA / "hard_disk_drive.csv")
    for cid in ("3", "4"):
        c = p.components[p.index(cid)]
        assert (c.human_feasibility, c.cobot_feasibility) == (19, 0)
