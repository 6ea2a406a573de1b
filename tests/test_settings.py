"""Run settings: validation and the plan-file form both ways."""
from __future__ import annotations

import pytest

from hrc_core import CellSettings, PillarWeights, Thresholds
from hrc_core.rewards import Alphas


def test_round_trip():
    s = CellSettings(weights=PillarWeights(10, 20, 30), skill="high", thresholds=Thresholds(10, 20, 2, 6),
                     outcome_model="fuzzy", variable_times=True, time_variations=(0, 0, 5), failures=True,
                     failure_theta=0.3)
    assert CellSettings.from_dict(s.to_dict()) == s


def test_alphas_override_round_trip():
    s = CellSettings(alphas_override=Alphas(H=50, E=50))
    again = CellSettings.from_dict(s.to_dict())
    assert again.alphas == Alphas(H=50, E=50)


@pytest.mark.parametrize("kwargs,field", [({"skill": "expert"}, "skill"), ({"outcome_model": "x"}, "outcome"),
                                          ({"time_variations": ()}, "time variations"),
                                          ({"failure_theta": 0}, "failure_theta")])
def test_invalid(kwargs, field):
    with pytest.raises(ValueError, match=field):
        CellSettings(**kwargs)


def test_objective_and_cycle_weight():
    assert CellSettings().objective == "cycle" and CellSettings().alphas.c == 1.0
    assert CellSettings(objective="thesis").alphas.c == 0.0
    assert CellSettings(objective="thesis", cycle_weight=5).alphas.c == 0.0
    assert CellSettings(cycle_weight=2.5).alphas.c == 2.5
    # alpha_c follows the economic pillar with alpha_t's mapping
    al = CellSettings(weights=PillarWeights(100, 0, 50)).alphas
    assert al.c == al.t > 1
    for s in (CellSettings(objective="thesis"), CellSettings(cycle_weight=3)):
        assert CellSettings.from_dict(s.to_dict()) == s
    # settings written before the objective existed were the thesis's model
    d = CellSettings().to_dict()
    del d["objective"], d["cycle_weight"]
    assert CellSettings.from_dict(d).objective == "thesis"
    with pytest.raises(ValueError, match="objective"):
        CellSettings(objective="fast")
    for bad in (-1, float("nan"), True):
        with pytest.raises(ValueError, match="cycle weight"):
            CellSettings(cycle_weight=bad)
