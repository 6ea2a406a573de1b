"""The study file (SPEC §8, hrc_core.study_spec): the simplex, configurations crossed with the grid and
set as settings, a bad key or value refused naming it (by parse_study and by the CLI), thresholds that
leave a task undoable refused before any run (moved from tests/test_study.py with the module)."""
from __future__ import annotations

from pathlib import Path

import pytest

from conftest import DATA
from hrc_core.cli import main
from hrc_core.study import expand
from hrc_core.study_spec import StudyError, parse_study, simplex

HDD = str(DATA / "hard_disk_drive.csv")


def study_doc(**grid):
    return {"study": {"name": "t", "products": [HDD], "planner": "greedy", "seeds": 2, "history": False},
            "grid": grid or {"weights": [[50, 50, 50], [100, 0, 0]]}}


def write_study(tmp_path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    return p


def run_cli(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------- the grid
def test_simplex_of_10_has_every_combination_summing_to_100():
    pts = simplex(10)
    assert len(pts) == 66 and len({tuple(p) for p in pts}) == 66
    assert all(sum(p) == 100 and all(v % 10 == 0 and 0 <= v <= 100 for v in p) for p in pts)
    assert [100, 0, 0] in pts and [0, 0, 100] in pts and [30, 30, 40] in pts


def test_configurations_cross_the_grid_and_set_training_fields():
    doc = {"study": {"name": "t", "products": [HDD], "planner": "trained", "seeds": [3], "history": False},
           "training": {"episodes": 5},
           "grid": {"skill": ["medium", "high"]},
           "configurations": [{"label": "c1", "epsilon": 0.0, "exploration": "none"},
                              {"label": "c2", "epsilon": 0.1, "epsilon_decay": 0.9975, "hidden": [8, 8, 8]}]}
    rows = expand(parse_study(doc))
    assert len(rows) == 4
    from hrc_core.study_spec import _build
    c2 = [r for r in rows if r.values["label"] == "c2"][0]
    cs, ts = _build(c2.values, c2.seed)
    assert ts.episodes == 5 and ts.epsilon_decay == 0.9975 and ts.seed == 3
    assert ts.human.hidden == (8, 8, 8) and ts.cobot.hidden == (8, 8, 8)


def test_alphas_override_and_nested_settings_by_field_name():
    doc = study_doc()
    doc["grid"] = {"alphas_override": [{"H": 0.1, "E": 0.1}, {"H": 50.0, "E": 50.0}]}
    rows = expand(parse_study(doc))
    from hrc_core.study_spec import _build
    cs, _ = _build(rows[-1].values)
    assert cs.alphas.H == 50.0 and cs.alphas.q == 1.0


# ---------------------------------------------------------------- refusals
@pytest.mark.parametrize("where,key,value,needle", [
    ("grid", "colour", ["red"], "'colour'"),
    ("settings", "skil", "medium", "'skil'"),
    ("grid", "skill", ["medium", "expert"], "skill must be one of"),
    ("grid", "weights", [[0, 0, 0]], "cannot all be 0"),
    ("grid", "weights", {"simplex": 7}, "'weights'"),
    ("grid", "planner", ["greedy", "oracle"], "unknown planner 'oracle'"),
    ("training", "episodes", 0, "episodes must be"),
    ("grid", "thresholds", [{"TD9": 1}], "TD9"),
    ("grid", "seed", [1, 2], "'seed'"),
])
def test_a_bad_key_or_value_is_refused_naming_it(where, key, value, needle):
    doc = study_doc()
    doc.setdefault(where, {})[key] = value
    with pytest.raises(StudyError) as e:
        parse_study(doc)
    assert needle in e.value.report()


def test_a_bad_study_file_exits_2_naming_the_key(tmp_path, capsys):
    p = write_study(tmp_path, f'[study]\nproducts = ["{HDD}"]\nplanner = "greedy"\n[grid]\nskil = ["high"]\n')
    code, out, err = run_cli(["study", p, "--out", tmp_path / "o", "--workers", "1"], capsys)
    assert code == 2 and "'skil'" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()
    code, _, err = run_cli(["study", write_study(tmp_path, "[study\n"), "--out", tmp_path / "o"], capsys)
    assert code == 2 and "not valid TOML" in err
    code, _, err = run_cli(["study", tmp_path / "none.toml", "--out", tmp_path / "o"], capsys)
    assert code == 2 and "cannot read" in err
    p = write_study(tmp_path, '[study]\nproducts = ["missing.csv"]\n')
    code, _, err = run_cli(["study", p, "--out", tmp_path / "o"], capsys)
    assert code == 2 and "missing.csv" in err


def test_thresholds_that_leave_a_task_undoable_are_refused_before_any_run():
    doc = study_doc()
    doc["grid"] = {"thresholds": [{"TF1": 1.0}, {"TF1": 1000.0, "TF2": 2000.0}]}   # nobody is feasible
    with pytest.raises(StudyError) as e:
        parse_study(doc)
    assert "cannot run with thresholds" in e.value.report() and "[grid] key 'thresholds'" in e.value.report()
