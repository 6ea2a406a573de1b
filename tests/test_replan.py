"""hrc_core/replan.py: the nominal optimum of a cell, the one place every planner that plays a plan with
repair gets it (issue 23: four homes, each with its own time limit, before)."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core import replan
from hrc_core.cell import Cell
from hrc_core.dispatch import Dispatcher
from hrc_core.exact import optimal_lists, solve
from hrc_core.policies import make_policy
from hrc_core.product import load_product
from hrc_core.settings import CellSettings
from hrc_core.training import PlanAnchor


@pytest.fixture(scope="module")
def hdd():
    return load_product(DATA / "hard_disk_drive.csv")


def test_the_nominal_optimum_is_the_exact_plan_of_the_cell_without_its_uncertainty(hdd):
    plain = Cell(hdd)
    assert replan.nominal_cell(plain) is plain
    rough = Cell(hdd, CellSettings(variable_times=True, failures=True, deviation=0.1))
    assert not replan.nominal_cell(rough).settings.uncertain
    result, lists = replan.nominal_optimum(rough)
    assert result.status == "OPTIMAL"
    assert lists == optimal_lists(solve(plain, time_limit=20, workers=1))
    with pytest.raises(ValueError, match="crisp"):
        replan.nominal_optimum(Cell(hdd, CellSettings(outcome_model="fuzzy")))


def test_repair_rolling_lookahead_the_dispatcher_and_the_anchor_all_ask_it_with_one_time_limit(hdd, monkeypatch):
    asked = []
    original = replan.nominal_optimum

    def recorded(cell, time_limit=replan.NOMINAL_SOLVE_SECONDS, seed=0):
        asked.append(time_limit)
        return original(cell, time_limit, seed)

    monkeypatch.setattr(replan, "nominal_optimum", recorded)
    rough = Cell(hdd, CellSettings(variable_times=True, failures=True))
    for name in ("repair", "rolling", "lookahead"):
        make_policy(name, rough)
    assert PlanAnchor.solve(rough) is not None
    Dispatcher(hdd, mode="repair")
    assert asked == [replan.NOMINAL_SOLVE_SECONDS] * 5
