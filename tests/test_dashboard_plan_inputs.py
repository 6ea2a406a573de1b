"""hrc_core.dashboard.plan_inputs: the Plan page's inputs and the run's settings made from them."""
from __future__ import annotations

import pytest

from hrc_core.dashboard.plan_inputs import default_inputs, settings_from_inputs, weights_from_inputs
from hrc_core.settings import CellSettings
from hrc_core.training import TrainingSettings


def test_settings_from_the_default_inputs_are_the_documented_defaults():
    cell, training = settings_from_inputs(default_inputs())
    assert cell == CellSettings() and training == TrainingSettings()
    with pytest.raises(ValueError, match="cannot all be 0"):
        settings_from_inputs(dict(default_inputs(), economic=0, social=0, environmental=0))


def test_weights_from_inputs():
    w = weights_from_inputs(dict(default_inputs(), economic=80, social=20, environmental=0))
    assert (w.economic, w.social, w.environmental) == (80.0, 20.0, 0.0)


def test_the_plan_pages_disturbance_choices_give_the_cell_settings():
    from hrc_core import load_product
    from hrc_core.disturbances import REALISTIC
    from conftest import DATA
    meter = load_product(DATA / "electric_meter.csv")
    inputs = default_inputs()
    assert not settings_from_inputs(inputs, meter)[0].uncertain
    real, _ = settings_from_inputs({**inputs, "disturbances": "realistic"}, meter)
    assert real.deviation == REALISTIC.deviation and real.cobot_mtbf > 0 and real.variable_times
    own, _ = settings_from_inputs({**inputs, "disturbances": "custom", "deviation_pct": 25.0, "condition_pct": 10.0,
                                   "cobot_mtbf": 30.0, "cobot_mttr": 3.0}, meter)
    assert (own.deviation, own.condition, own.cobot_mtbf, own.cobot_mttr) == (0.25, 0.1, 30.0, 3.0)
    with pytest.raises(ValueError, match="cobot"):
        settings_from_inputs({**inputs, "disturbances": "custom", "cobot_mtbf": 30.0}, meter)
