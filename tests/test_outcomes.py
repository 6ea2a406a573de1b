"""Outcome tables (SPEC §2.2): every cell of the crisp tables, and the fuzzy model's ranges."""
from __future__ import annotations

import pytest

from conftest import csv_bytes, mini_rows, set_cell
from hrc_core import CellSettings, parse_product
from hrc_core.outcomes import outcome_tables


def product_with(difficulty_strength: str, human_f: str, cobot_f: str):
    # one leaf (pcb, id 4, degree 1): difficulty = strength + 8.6
    rows = set_cell(mini_rows(), "4", "strength", difficulty_strength)
    set_cell(rows, "4", "human_feasibility", human_f)
    set_cell(rows, "4", "cobot_feasibility", cobot_f)
    return parse_product(csv_bytes(rows))


LOW_D, MED_D, HIGH_D = "1", "8", "12"      # 9.6, 16.6, 20.6


@pytest.mark.parametrize("skill,strength,expected", [
    ("acceptable", LOW_D, (2, 7, -10)), ("acceptable", MED_D, (3, 2, 10)), ("acceptable", HIGH_D, (3, 2, 10)),
    ("medium", LOW_D, (1, 10, -10)), ("medium", MED_D, (2, 7, 10)), ("medium", HIGH_D, (3, 2, 10)),
    ("high", LOW_D, (1, 10, -10)), ("high", MED_D, (1, 10, 10)), ("high", HIGH_D, (1, 10, 15)),
])
def test_human_table(skill, strength, expected):
    h, _ = outcome_tables(product_with(strength, "10", "10"), CellSettings(skill=skill))
    assert (h.units[3], h.quality[3], h.role[3]) == expected and h.completed[3]


@pytest.mark.parametrize("feas,strength,expected", [
    ("10", LOW_D, (True, 1, 10, 10)), ("10", MED_D, (True, 2, 7, 0)), ("10", HIGH_D, (False, 3, 0, 0)),
    ("3", LOW_D, (True, 2, 7, 10)), ("3", MED_D, (True, 3, 2, 0)), ("3", HIGH_D, (False, 3, 0, 0)),
])
def test_cobot_table(feas, strength, expected):
    _, c = outcome_tables(product_with(strength, "10", feas), CellSettings())
    assert (c.completed[3], c.units[3], c.quality[3], c.role[3]) == expected
    assert c.fixed_reward[3] == (-20.0 if strength == HIGH_D else 0.0)


def test_low_feasibility_fails_for_either():
    p = product_with(LOW_D, "10", "0.5")
    _, c = outcome_tables(p, CellSettings())
    assert (c.completed[3], c.units[3], c.fixed_reward[3]) == (False, 3, -10.0)
    p = product_with(LOW_D, "0.5", "10")
    h, _ = outcome_tables(p, CellSettings())
    assert (h.completed[3], h.units[3], h.fixed_reward[3]) == (False, 3, -10.0)


def test_fuzzy_model_keeps_completion_and_role_and_stays_in_range():
    p = product_with(MED_D, "10", "10")
    crisp = outcome_tables(p, CellSettings(skill="acceptable"))
    fz = outcome_tables(p, CellSettings(skill="acceptable", outcome_model="fuzzy"))
    for a, b in zip(crisp, fz):
        assert a.completed == b.completed and a.role == b.role
        assert all(1 <= u <= 3 for u, ok in zip(b.units, b.completed) if ok)
        assert all(2 <= q <= 10 for q, ok in zip(b.quality, b.completed) if ok)
    # acceptable skill on Medium difficulty: Algorithm 5 says High time, Low quality
    assert fz[0].units[3] > 2 and fz[0].quality[3] < 6


@pytest.mark.parametrize("strength,human_f,cobot_f", [
    *((d, "10", f) for d in (LOW_D, MED_D, HIGH_D) for f in ("10", "3", "0.5")),
    (LOW_D, "0.5", "10"), (LOW_D, "0.5", "3")])   # a product the person cannot finish alone is refused otherwise
def test_completed_is_the_products_completable_rule(strength, human_f, cobot_f):
    from hrc_core.product import completable
    p = product_with(strength, human_f, cobot_f)
    s = CellSettings()
    h, c = outcome_tables(p, s)
    assert tuple(zip(h.completed, c.completed)) == completable(p, s.difficulty_weights, s.thresholds)


def test_infeasible_cobot_on_a_high_task_costs_not_completed_not_too_difficult():
    _, c = outcome_tables(product_with(HIGH_D, "10", "0.5"), CellSettings())
    assert (c.completed[3], c.fixed_reward[3]) == (False, -10.0)
