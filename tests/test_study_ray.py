"""A study on a local Ray (2 CPUs, a tiny grid): the same rows as in this process, from two workers."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core.cli import main
from hrc_core.study import SerialExecutor, parse_study, run_study
from hrc_core.study_table import read_table

pytest.importorskip("ray")

HDD = str(DATA / "hard_disk_drive.csv")


def test_study_on_local_ray_equals_the_serial_run(tmp_path, capsys):
    study_file = tmp_path / "s.toml"
    study_file.write_text(f"""
[study]
name = "ray"
products = ["{HDD}"]
planner = "trained"
seeds = 2
history = false
[training]
episodes = 8
[grid]
planner = ["trained", "greedy", "random"]
weights = [[50, 50, 50], [20, 80, 0]]
""", encoding="utf-8")
    code = main(["study", str(study_file), "--out", str(tmp_path / "ray"), "--workers", "2"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "Ray ready" in err and "rows 12/12 done" in err
    import tomllib
    study = parse_study(tomllib.loads(study_file.read_text()), base=tmp_path)
    run_study(study, tmp_path / "serial", SerialExecutor(), progress=lambda p: None)
    ray_rows = read_table(tmp_path / "ray").set_index("row_key").sort_index()
    serial = read_table(tmp_path / "serial").set_index("row_key").sort_index()
    assert len(ray_rows) == 12 and list(ray_rows.index) == list(serial.index)
    kpis = [c for c in serial.columns if c.startswith("kpi.")]
    assert (ray_rows[kpis] == serial[kpis]).all().all()
    # the rows ran in Ray's worker processes, two of them at once
    assert ray_rows["worker"].nunique() >= 2
    assert not set(ray_rows["worker"]) & set(serial["worker"])
