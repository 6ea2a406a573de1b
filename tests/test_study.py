"""Studies (SPEC §8): grid expansion, row keys, a row equal to the CLI's run, resume after a kill,
the table files and the run history. No Ray here (tests/test_study_ray.py has it); reading and checking
a study file is tested in tests/test_study_spec.py."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import DATA
from hrc_core import Plan
from hrc_core.study import (SerialExecutor, StudyProgress, expand, load_study, parse_study, run_row,
                            run_study)
from hrc_core.study_table import CSV_NAME, PARQUET_NAME, StudyTable, read_plan, read_table
from test_study_spec import run_cli, study_doc, write_study  # the helpers of both files, in one place

ROOT = Path(__file__).resolve().parent.parent
HDD = str(DATA / "hard_disk_drive.csv")


# ---------------------------------------------------------------- the grid
def test_expand_is_the_cartesian_product_times_seeds_and_products():
    doc = study_doc(weights=[[50, 50, 50], [100, 0, 0]], skill=["medium", "high", "acceptable"])
    doc["study"]["products"] = [HDD, str(DATA / "electric_meter.csv")]
    rows = expand(parse_study(doc))
    assert len(rows) == 2 * 3 * 2 * 2
    assert len({r.key for r in rows}) == len(rows)
    assert {(r.values["skill"], tuple(r.values["weights"]), r.seed, r.product_name) for r in rows} == {
        (s, tuple(w), k, p) for s in ("medium", "high", "acceptable") for w in ([50, 50, 50], [100, 0, 0])
        for k in (0, 1) for p in ("hard_disk_drive", "electric_meter")}


def test_row_key_is_stable_and_names_what_decides_the_result():
    a = expand(parse_study(study_doc()))
    b = expand(parse_study(study_doc()))
    assert [r.key for r in a] == [r.key for r in b]
    # the same settings said twice give one row; a label does not change a row
    doc = study_doc(skill=["medium", "medium"])
    assert len(expand(parse_study(doc))) == 2
    doc = study_doc()
    doc["configurations"] = [{"label": "x"}]
    assert {r.key for r in expand(parse_study(doc))} == {r.key for r in a}
    # a threshold does
    doc = study_doc()
    doc["settings"] = {"thresholds": {"TD1": 14.0}}
    assert not ({r.key for r in expand(parse_study(doc))} & {r.key for r in a})



# ---------------------------------------------------------------- a row is the CLI's run
def _kpis_and_attempts(plan: Plan):
    return plan.kpis, [(a.task, a.operator, a.start, a.end, a.outcome, a.reward) for a in plan.attempts]


def test_a_trained_row_equals_the_cli_plan(tmp_path, capsys):
    doc = {"study": {"name": "t", "products": [HDD], "planner": "trained", "seeds": [1], "history": False},
           "settings": {"skill": "high", "weights": [70, 20, 10]}, "training": {"episodes": 12}}
    (spec,) = expand(parse_study(doc))
    res = run_row(spec)
    out = tmp_path / "p.json"
    code, _, err = run_cli(["plan", HDD, "--out", out, "--episodes", 12, "--seed", 1, "--skill", "high",
                            "--economic", 70, "--social", 20, "--environmental", 10, "--method", "learned"], capsys)
    assert code == 0, err
    cli = Plan.from_json(out.read_text())
    row = Plan.from_json(res.plan_json)
    assert _kpis_and_attempts(row) == _kpis_and_attempts(cli)
    assert res.row["kpi.episode_reward"] == cli.kpis["episode_reward"]
    assert res.row["settings.weights.economic"] == 70 and res.row["training.episodes"] == 12


def test_a_best_row_equals_the_cli_plan_and_is_at_least_every_candidate(tmp_path, capsys):
    doc = {"study": {"name": "t", "products": [HDD], "planner": "best", "seeds": [1], "history": False},
           "settings": {"weights": [100, 0, 0]}, "training": {"episodes": 12}}
    (spec,) = expand(parse_study(doc))
    res = run_row(spec)
    out = tmp_path / "p.json"
    code, _, err = run_cli(["plan", HDD, "--out", out, "--episodes", 12, "--seed", 1, "--economic", 100,
                            "--social", 0, "--environmental", 0], capsys)
    assert code == 0, err
    cli, row = Plan.from_json(out.read_text()), Plan.from_json(res.plan_json)
    assert _kpis_and_attempts(row) == _kpis_and_attempts(cli)
    assert row.settings["method"] in ("exact", "learned", "copilot") and res.row["status"] == "OPTIMAL"
    assert all(row.kpis["episode_reward"] >= c["kpis"]["episode_reward"]
               for c in row.extra["candidates"].values() if c["kpis"])


@pytest.mark.parametrize("policy", ["random", "greedy", "fuzzy"])
def test_a_baseline_row_equals_the_cli_simulate(tmp_path, capsys, policy):
    doc = {"study": {"name": "t", "products": [HDD], "planner": policy, "seeds": [4], "history": False},
           "settings": {"variable_times": True, "failures": True}}
    (spec,) = expand(parse_study(doc))
    row = Plan.from_json(run_row(spec).plan_json)
    out = tmp_path / "p.json"
    code, _, err = run_cli(["simulate", HDD, "--out", out, "--policy", policy, "--seed", 4,
                            "--variable-times", "--failures"], capsys)
    assert code == 0, err
    assert _kpis_and_attempts(row) == _kpis_and_attempts(Plan.from_json(out.read_text()))


def test_an_exact_row_equals_the_cli_optimal(tmp_path, capsys):
    doc = {"study": {"name": "t", "products": [HDD], "planner": "exact", "seeds": [0], "history": False,
                     "time_limit": 10}}
    (spec,) = expand(parse_study(doc))
    res = run_row(spec)
    out = tmp_path / "p.json"
    code, _, err = run_cli(["optimal", HDD, "--out", out, "--time-limit", 10, "--workers", 1], capsys)
    assert code == 0, err
    assert res.row["status"] == "OPTIMAL"
    assert Plan.from_json(res.plan_json).kpis == Plan.from_json(out.read_text()).kpis


# ---------------------------------------------------------------- the table, resume, the history
def test_run_study_writes_csv_parquet_plans_and_resumes_without_doubling(tmp_path):
    study = parse_study(study_doc(weights=[[50, 50, 50], [100, 0, 0]], skill=["medium", "high"]))
    out = tmp_path / "o"
    lines = []
    prog = run_study(study, out, SerialExecutor(), progress=lambda p: lines.append(p.line()),
                     should_stop=lambda: len(lines) > 3)          # stop after 3 rows
    assert prog.done == 3 and len(read_table(out)) == 3
    prog = run_study(study, out, SerialExecutor(), progress=lambda p: lines.append(p.line()))
    assert (prog.skipped, prog.done, prog.total) == (3, 5, 8)
    df = read_table(out)
    assert len(df) == 8 and df["row_key"].is_unique
    assert set(df["row_key"]) == {r.key for r in expand(study)}
    pq = read_table(out, prefer_parquet=True)
    assert (out / PARQUET_NAME).exists() and len(pq) == 8
    assert list(pq["kpi.makespan"]) == list(df["kpi.makespan"])
    # every row's plan is beside the table and matches its KPIs
    for _, r in df.iterrows():
        assert Plan.from_json(read_plan(out, r["row_key"])).kpis["makespan"] == r["kpi.makespan"]
    assert {"worker", "wall_seconds", "cpu_seconds", "settings.skill", "kpi.human_exposure", "kpi.episode_reward"} <= set(df.columns)
    assert "rows 8/8 done (3 already there)" in lines[-1]
    # a third run has nothing to do
    assert run_study(study, out, SerialExecutor(), progress=lambda p: None).done == 0
    assert len(read_table(out)) == 8


def test_a_line_cut_short_by_a_kill_is_dropped_and_rerun(tmp_path):
    study = parse_study(study_doc())
    out = tmp_path / "o"
    run_study(study, out, SerialExecutor(), progress=lambda p: None)
    full = read_table(out)
    data = (out / CSV_NAME).read_bytes()
    lines = data.splitlines(keepends=True)
    (out / CSV_NAME).write_bytes(b"".join(lines[:-1]) + lines[-1][:40])   # the last row half written
    assert len(StudyTable(out).rows()) == len(full) - 1
    prog = run_study(study, out, SerialExecutor(), progress=lambda p: None)
    assert prog.done == 1
    again = read_table(out)
    assert len(again) == len(full) and again["row_key"].is_unique
    assert sorted(again["kpi.episode_reward"]) == sorted(full["kpi.episode_reward"])


def test_kill_the_cli_and_rerun_no_row_lost_or_doubled(tmp_path):
    study_file = write_study(tmp_path, f"""
[study]
name = "kill"
products = ["{HDD}"]
planner = "trained"
seeds = 6
history = false
[training]
episodes = 40
""")
    out = tmp_path / "o"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-m", "hrc_core", "study", str(study_file), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(StudyTable(out).rows() if out.exists() else []) < 2:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    before = StudyTable(out).rows()
    assert 2 <= len(before) < 6, "the study should have been killed part-way"
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert f"{len(before)} already there" in r.stdout
    after = StudyTable(out).rows()
    assert len(after) == 6 and len({x["row_key"] for x in after}) == 6
    assert after[:len(before)] == before
    assert sorted(int(x["seed"]) for x in after) == list(range(6))


def test_rows_go_to_the_run_history(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HRC_DATABASE_URL", f"sqlite:///{tmp_path / 'runs.sqlite'}")
    p = write_study(tmp_path, f'[study]\nname = "h"\nproducts = ["{HDD}"]\nplanner = "fuzzy"\nseeds = 3\n')
    code, out, err = run_cli(["study", p, "--out", tmp_path / "o", "--workers", "1"], capsys)
    assert code == 0, err
    assert "rows 3/3 done" in err and "rows/s" in err and "left" in err
    from hrc_core.store import RunStore
    store = RunStore(f"sqlite:///{tmp_path / 'runs.sqlite'}")
    df = read_table(tmp_path / "o")
    assert store.count() == 3
    for _, r in df.iterrows():
        rec = store.get_run(int(r["run_id"]))
        assert rec.kpis["episode_reward"] == r["kpi.episode_reward"]
        assert rec.training_settings["row_key"] == r["row_key"] and rec.training_settings["study"] == "h"


def test_progress_line_says_rows_rate_and_time_left():
    p = StudyProgress(total=10, skipped=2, done=4, started=0.0)
    assert p.line(now=8.0) == "rows 6/10 done (2 already there), 0.50 rows/s, 8 s left"
    assert "unknown" in StudyProgress(total=3, skipped=0, started=0.0).line(now=1.0)


# ---------------------------------------------------------------- the presets
def test_the_simplex_preset_has_66_rows_on_the_meter():
    rows = expand(load_study(ROOT / "studies" / "weights_simplex.toml"))
    assert len(rows) == 66 and {r.product_name for r in rows} == {"electric_meter"}
    assert {r.planner for r in rows} == {"best"} and {r.seed for r in rows} == {0}


_HAS_OBJECTIVE = "objective" in {f.name for f in __import__("dataclasses").fields(__import__("hrc_core").CellSettings)}


@pytest.mark.skipif(not _HAS_OBJECTIVE, reason="CellSettings.objective is not in this branch yet (issue 12)")
def test_the_thesis_presets_expand_on_objective_thesis():
    from hrc_core.study import _build
    t76 = expand(load_study(ROOT / "studies" / "table_7_6.toml"))
    assert len(t76) == 26 * 10 and len({r.values["label"] for r in t76}) == 26
    c18 = [r for r in t76 if r.values["label"] == "configuration 18"][0]
    cs, ts = _build(c18.values, c18.seed)
    assert cs.objective == "thesis" and ts.human.hidden == (8, 8, 8, 8)
    assert (ts.epsilon, ts.epsilon_decay, ts.exploration, ts.episodes) == (0.1, 0.975, "fuzzy", 300)
    social = expand(load_study(ROOT / "studies" / "alpha_social.toml"))
    assert len(social) == 30
    assert sorted({_build(r.values)[0].alphas.H for r in social}) == [0.1, 10.0, 50.0]
    assert {_build(r.values)[0].objective for r in social} == {"thesis"}


@pytest.mark.skipif(not _HAS_OBJECTIVE, reason="CellSettings.objective is not in this branch yet (issue 12)")
def test_a_row_on_objective_thesis_equals_the_cli_with_objective_thesis(tmp_path, capsys):
    doc = {"study": {"name": "t", "products": [HDD], "planner": "trained", "seeds": [2], "history": False},
           "settings": {"objective": "thesis"}, "training": {"episodes": 10}}
    (spec,) = expand(parse_study(doc))
    res = run_row(spec)
    out = tmp_path / "p.json"
    code, _, err = run_cli(["plan", HDD, "--out", out, "--episodes", 10, "--seed", 2, "--objective", "thesis",
                            "--method", "learned"], capsys)
    assert code == 0, err
    assert _kpis_and_attempts(Plan.from_json(res.plan_json)) == _kpis_and_attempts(Plan.from_json(out.read_text()))
    assert res.row["settings.objective"] == "thesis"
