"""The fuzzy systems: every rule of Tables 7.2/7.3 encoded as written, every input fires a rule."""
from __future__ import annotations

import numpy as np
import pytest

from hrc_core import fuzzy
from hrc_core.fuzzy import (COBOT_COPILOT_RULES, HUMAN_COPILOT_RULES, OUTCOME_RULES, _copilot_system,
                            copilot_effectiveness, fuzzy_outcomes)

# Table 7.2 and 7.3 as printed in the thesis: rule number -> (difficulty, feasibility, effectiveness)
TABLE_7_2 = {1: ("Low", "High", "High"), 2: ("Low", "Medium", "Medium"), 3: ("Low", "Low", "Low"),
             4: ("Medium", "High", "Medium"), 5: ("Medium", "Medium", "Medium"), 6: ("Medium", "Low", "Low"),
             7: ("High", "High", "Low"), 8: ("High", "Medium", "Low"), 9: ("High", "Low", "Low")}
TABLE_7_3 = {1: ("Low", "High", "Low"), 2: ("Low", "Medium", "Medium"), 3: ("Low", "Low", "Low"),
             4: ("Medium", "High", "Medium"), 5: ("Medium", "Medium", "Medium"), 6: ("Medium", "Low", "Low"),
             7: ("High", "High", "High"), 8: ("High", "Medium", "High"), 9: ("High", "Low", "Low")}
TD, TF = (14.9, 19.0), (1.0, 5.0)


@pytest.mark.parametrize("operator,table,printed", [("cobot", COBOT_COPILOT_RULES, TABLE_7_2),
                                                    ("human", HUMAN_COPILOT_RULES, TABLE_7_3)])
def test_rule_tables_as_written(operator, table, printed):
    assert {k: r for k, r in enumerate(table, 1)} == printed
    system = _copilot_system(operator, (5.0, 40.0), (0.0, 19.0), TD, TF)
    rules = list(system.rules)
    assert len(rules) == 9
    for k, rule in enumerate(rules, 1):
        d, f, e = printed[k]
        text = str(rule)
        assert f"difficulty[{d}]" in text and f"feasibility[{f}]" in text and f"effectiveness[{e}]" in text


@pytest.mark.parametrize("operator", ["human", "cobot"])
def test_every_input_fires_a_rule(operator):
    d = np.linspace(5, 40, 36)
    f = np.linspace(0, 19, 20)
    dd, ff = np.meshgrid(d, f)
    eff = copilot_effectiveness(operator, dd.ravel(), ff.ravel(), TD, TF)
    assert eff.shape == (dd.size,) and np.all(np.isfinite(eff))
    assert np.all((eff >= 0) & (eff <= 1))


def test_copilot_prefers_as_the_tables_say():
    # difficulty range 5..40, feasibility 0..19
    d = np.array([5.0, 40.0, 5.0, 40.0, 20.0])
    f = np.array([19.0, 19.0, 0.0, 0.0, 10.0])
    cob = copilot_effectiveness("cobot", d, f, TD, TF)
    hum = copilot_effectiveness("human", d, f, TD, TF)
    assert cob[0] > cob[1]                      # cobot: easy & feasible (High) beats hard (Low)
    assert hum[1] > hum[0]                      # person: hard & feasible (High) beats easy & feasible (Low)
    assert cob[2] < cob[0] and hum[3] < hum[1]  # Low feasibility is Low effectiveness


def test_array_and_single_evaluations_agree():
    d = np.array([8.0, 15.0, 30.0])
    f = np.array([2.0, 10.0, 19.0])
    together = copilot_effectiveness("human", d, f, TD, TF)
    # single evaluations over the same ranges (pad with the range ends so the memberships match)
    for k in range(3):
        one = copilot_effectiveness("human", [d.min(), d[k], d.max()], [f.min(), f[k], f.max()], TD, TF)
        assert one[1] == pytest.approx(together[k])


@pytest.mark.parametrize("who", list(OUTCOME_RULES))
def test_outcome_systems_cover_every_combination(who):
    combos = {(d, f) for d in fuzzy.TERMS for f in fuzzy.TERMS}
    assert set(OUTCOME_RULES[who]) == combos
    d = np.linspace(5, 40, 15)
    f = np.linspace(1, 19, 15)
    t, q = fuzzy_outcomes(who, d, f, TD, TF)
    assert np.all((t >= 1) & (t <= 3)) and np.all((q >= 2) & (q <= 10))


def test_skill_orders_fuzzy_outcomes():
    d = np.array([8.0, 16.0, 30.0])
    f = np.array([10.0, 10.0, 10.0])
    t_acc, q_acc = fuzzy_outcomes("acceptable", d, f, TD, TF)
    t_high, q_high = fuzzy_outcomes("high", d, f, TD, TF)
    assert np.all(t_high <= t_acc) and np.all(q_high >= q_acc)
