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
