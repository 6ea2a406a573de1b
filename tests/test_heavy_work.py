"""One writer per study folder, one folder per browser on the Trade-offs page, one limit for all heavy work
(issue 26, MEDIUM): two studies on one ``--out`` lost and doubled rows; two people studying one product wrote
one folder; studies (up to 64 Ray workers) and "Plan with these agents" were not counted by the training cap."""
from __future__ import annotations

import time
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from conftest import DATA
from hrc_core import cli
from hrc_core.dashboard import job_registry
from hrc_core.dashboard.job_registry import JobLimitReached, JobRegistry
from hrc_core.dashboard.study_job import StudyJob, session_root
from hrc_core.study import SerialExecutor, parse_study, run_study
from hrc_core.study_table import StudyBusy, StudyTable

APP = str(Path(__file__).resolve().parent.parent / "app.py")


def _doc() -> dict:
    return {"study": {"name": "tiny", "products": [str(DATA / "hard_disk_drive.csv")], "planner": "greedy",
                      "seeds": [0, 1], "history": False}}


def test_a_second_study_on_a_folder_being_written_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    writer = StudyTable(out, lock=True)              # a study writing the folder now
    try:
        with pytest.raises(StudyBusy, match="being written by another study"):
            run_study(parse_study(_doc()), out, SerialExecutor(), progress=lambda p: None)
        toml = tmp_path / "s.toml"
        toml.write_text(f'[study]\nproducts = ["{DATA / "hard_disk_drive.csv"}"]\nplanner = "greedy"\n'
                        "history = false\n", encoding="utf-8")
        assert cli.main(["study", str(toml), "--out", str(out), "--workers", "1"]) == cli.EXIT_BAD_INPUT
        assert "being written by another study" in capsys.readouterr().err
    finally:
        writer.close()
    prog = run_study(parse_study(_doc()), out, SerialExecutor(), progress=lambda p: None)   # free again
    assert prog.done == 2 and len(StudyTable(out).rows()) == 2


def test_studies_and_held_work_count_against_the_one_limit():
    class Job:
        finished = False

        def start(self):
            pass

        def stop(self):
            self.finished = True

    reg = JobRegistry(limit=4, reap_thread=False)
    study = reg.start("a:study", Job(), cores=3)      # a study of three workers
    reg.start("b", Job())                             # one training run: four cores busy
    assert reg.busy_cores() == 4
    with pytest.raises(JobLimitReached, match="busy .* on 4 of the 4 cores"):
        reg.start("c", Job())
    with pytest.raises(JobLimitReached, match="busy"):
        with reg.hold("c:agents"):
            pass
    study.stop()
    with reg.hold("c:agents"):                        # a plan with saved agents holds one core...
        assert reg.busy_cores() == 2
    assert reg.busy_cores() == 1                      # ...until it is done
    with pytest.raises(JobLimitReached, match="would take 64 cores and the server allows 4"):
        reg.start("d:study", Job(), cores=64)


def test_a_study_jobs_cores_are_its_workers():
    assert StudyJob(Path("x"), workers=8).cores == 8 and StudyJob(Path("x")).cores == 1


@pytest.fixture
def studies(tmp_path, monkeypatch):
    monkeypatch.setenv("HRC_DATABASE_URL", f"sqlite:///{tmp_path / 'runs.sqlite'}")
    monkeypatch.setenv("HRC_STUDY_DIR", str(tmp_path / "studies"))
    monkeypatch.setattr(job_registry, "_REGISTRY", JobRegistry(limit=2, reap_thread=False))
    started: list = []
    monkeypatch.setattr(StudyJob, "start", lambda self: started.append(self) or self)
    return tmp_path / "studies", started


def _run_study_on_the_page() -> AppTest:
    at = AppTest.from_file(APP, default_timeout=60).run()
    at.switch_page("pages/6_Trade_offs.py").run()
    at.number_input(key="to_workers").set_value(1).run()
    at.button(key="to_run").click().run()
    assert not at.exception, [e.value for e in at.exception]
    return at


def test_two_browsers_studying_one_product_write_two_folders(studies):
    root, started = studies
    first, second = _run_study_on_the_page(), _run_study_on_the_page()
    assert len(started) == 2
    a, b = (s.folder for s in started)
    assert a != b and a.parent != b.parent and {a.parent.parent, b.parent.parent} == {root}
    assert a.parent.name.startswith("session-") and b.parent.name.startswith("session-")
    assert session_root("k1", root) != session_root("k2", root) and "k1" not in str(session_root("k1", root))


def test_a_study_over_the_limit_is_refused_on_the_page(studies):
    root, started = studies
    at = AppTest.from_file(APP, default_timeout=60).run()
    at.switch_page("pages/6_Trade_offs.py").run()
    at.number_input(key="to_workers").set_value(3).run()           # the limit is 2 cores
    at.button(key="to_run").click().run()
    assert not at.exception and started == []
    assert "would take 3 cores" in " ".join(e.value for e in at.error)


def test_a_live_session_that_solves_at_its_start_is_refused_when_the_server_is_full(studies):
    job_registry.registry().start("someone else", type("Busy", (), {"finished": False, "start": lambda self: None,
                                                                    "stop": lambda self: None})(), cores=2)
    at = AppTest.from_file(APP, default_timeout=60).run()
    at.switch_page("pages/4_Live_cell.py").run()
    at.radio(key="live_source").set_value("Repair: the optimal plan, repaired as the cell goes, on the current "
                                          "product").run()
    at.button(key="live_start").click().run()
    assert not at.exception, [e.value for e in at.exception]
    assert "cannot start now" in " ".join(e.value for e in at.error) and "hrc_live" not in at.session_state
