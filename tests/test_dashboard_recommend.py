from __future__ import annotations

import json

from hrc_core.dashboard.recommend import RESULTS, recommendation
from hrc_core.settings import CellSettings

UNCERTAIN = CellSettings(variable_times=True, failures=True)


def results(tmp_path, rows):
    p = tmp_path / "r.json"
    p.write_text(json.dumps({"episodes": 7, "uncertainty": "variable times and failures", "rows": rows}))
    return p


def row(product, n, policy, reward, objective="cycle"):
    return {"objective": objective, "product": product, "n": n, "policy": policy, "mean_reward": reward,
            "mean_makespan": 10.0, "decision_p95_s": 0.5 if policy == "rolling" else 1e-5}


def test_the_best_measured_method_is_recommended_with_its_figures(tmp_path):
    p = results(tmp_path, [row("meter", 35, "greedy", 300.0), row("meter", 35, "repair", 350.0),
                           row("meter", 35, "rolling", 340.0), row("hdd", 15, "rolling", 999.0)])
    line = recommendation("electric meter", 35, UNCERTAIN, p)
    assert line.startswith("Recommended under uncertainty: repair")
    assert "350.0" in line and "rolling 340.0" in line and "greedy 300.0" in line and "7 episodes" in line
    assert "999" not in line


def test_a_generated_product_takes_the_nearest_measured_size_and_objectives_stay_apart(tmp_path):
    p = results(tmp_path, [row("gen20", 20, "greedy", 1.0), row("gen20", 20, "rolling", 2.0),
                           row("gen50", 50, "greedy", 5.0), row("gen50", 50, "rolling", 4.0)])
    assert "rolling" in recommendation("generated-22-0", 22, UNCERTAIN, p).split("—")[0]
    assert "greedy" in recommendation("mine", 45, UNCERTAIN, p).split("—")[0]
    assert recommendation("mine", 45, UNCERTAIN.replace(objective="thesis"), p) is None


def test_a_deterministic_cell_is_the_exact_planners_and_no_file_is_no_line(tmp_path):
    assert "exact planner" in recommendation("electric meter", 35, CellSettings(), tmp_path / "none.json")
    assert recommendation("electric meter", 35, UNCERTAIN, tmp_path / "none.json") is None


def test_the_committed_results_cover_the_case_studies():
    assert RESULTS.exists()
    for name, n in (("hard disk drive", 15), ("electric meter", 35)):
        assert recommendation(name, n, UNCERTAIN).startswith("Recommended under uncertainty")
