"""hrc_core.dashboard.jobs: the training thread, its progress, the plans beside the learned one, a run stored."""
from __future__ import annotations

import time

import pytest

from conftest import DATA
from hrc_core.cell import Cell
from hrc_core.dashboard.jobs import (COPILOT, LEARNED, OPTIMUM, ExactSummary, LiveCurve, Progress, TrainingJob,
                                     exact_applies, exact_optimum, proof_out_of_reach, store_run_result)
from hrc_core.plan import validate_plan
from hrc_core.product import load_product
from hrc_core.settings import CellSettings
from hrc_core.store import RunStore
from hrc_core.training import TrainingSettings

METER = (DATA / "electric_meter.csv").read_bytes()

pytestmark = pytest.mark.usefixtures("database")


def test_job_trains_in_a_thread_and_builds_every_plan():
    product = load_product(METER)
    job = TrainingJob(product, METER, CellSettings(), TrainingSettings(episodes=8), exact_seconds=0).start()
    assert job.join(60)
    snap = job.snapshot()
    assert snap.phase == "done" and snap.episode == 8 and len(snap.rewards_total) == 8
    out = job.result
    assert validate_plan(out.plan, product) == [] and validate_plan(out.copilot_plan, product) == []
    assert set(out.kpis_by_plan()) >= {LEARNED, COPILOT}
    assert {a.decided_by for a in out.copilot_plan.attempts} == {"fuzzy"}
    assert not out.stopped and out.agents


def test_job_stops_when_asked():
    product = load_product(METER)
    job = TrainingJob(product, METER, CellSettings(), TrainingSettings(episodes=100_000), exact_seconds=0).start()
    deadline = time.time() + 30
    while job.snapshot().episode < 3 and time.time() < deadline:
        time.sleep(0.02)
    job.stop()
    assert job.join(60)
    assert job.result.stopped and job.snapshot().episode < 100_000
    assert validate_plan(job.result.plan, product) == []


def test_job_reports_a_failure_as_a_message():
    product = load_product(METER)
    job = TrainingJob(product, METER, CellSettings(), TrainingSettings(episodes=3), exact_seconds=0)
    job.product_data = None            # storing would fail later; break training itself instead:
    job.cell_settings = "not settings"
    job.start().join(30)
    assert job.snapshot().phase == "failed" and job.error and job.result is None


def test_exact_optimum_is_skipped_where_it_does_not_apply():
    cell = Cell(load_product(METER), CellSettings(failures=True))
    assert exact_optimum(cell, 5).status == "skipped"
    assert exact_optimum(Cell(load_product(METER)), 0).status == "skipped"
    res = exact_optimum(Cell(load_product(METER)), 5)
    assert res.status != "error", res.message          # the solver's own status
    assert res.plan is not None and validate_plan(res.plan, load_product(METER)) == []


def test_an_unproven_optimum_says_its_gap_and_that_the_proof_is_out_of_reach():
    from types import SimpleNamespace
    msg = proof_out_of_reach("FEASIBLE", SimpleNamespace(gap=0.0262, bound=762.5), 60)
    assert msg.startswith("FEASIBLE, gap 2.62 %: the proof of the optimum is out of reach within 60 s")
    assert "bound 762.50" in msg
    assert "gap" not in proof_out_of_reach("FEASIBLE", SimpleNamespace(gap=float("inf"), bound=None), 5)
    from hrc_core.generate import generate_product
    res = exact_optimum(Cell(generate_product(100, seed=0)), 1)      # far too short for a proof at 100
    assert res.plan is not None and res.status == "FEASIBLE"
    assert "gap" in res.message and "out of reach within 1 s" in res.message


def test_exact_applies_only_to_the_deterministic_crisp_cell():
    assert exact_applies(CellSettings())
    for changed in (dict(outcome_model="fuzzy"), dict(variable_times=True), dict(failures=True)):
        assert not exact_applies(CellSettings(**changed)), changed


def _progress(**kw) -> Progress:
    base = dict(phase="training", episode=3, episodes=12, elapsed=1.25, seconds_left=75.0, rewards_human=[],
                rewards_cobot=[], rewards_total=[], stop_requested=False)
    return Progress(**{**base, **kw})


def test_progress_says_where_the_run_is():
    assert _progress().fraction == 0.25 and _progress(episodes=0).fraction == 0.0
    assert _progress().text() == "Episode 3 of 12, about 1 min 15 s of training left; 1.2 s elapsed"
    assert _progress(seconds_left=None, stop_requested=True).text() == (
        "Episode 3 of 12; 1.2 s elapsed (stopping after this episode)")
    assert _progress(phase="planning").text().startswith("Training done (3 episodes)")
    assert _progress(phase="saving").text() == "Saving the run; 1.2 s elapsed"
    assert _progress(phase="failed", error="boom").text() == "The run failed: boom"
    assert _progress(phase="done").text() == "Done: 3 episodes in 1.2 s"


def test_a_finished_run_is_stored_with_what_it_was_compared_with(database):
    product = load_product(METER)
    job = TrainingJob(product, METER, CellSettings(), TrainingSettings(episodes=3), exact_seconds=0).start()
    assert job.join(60) and job.snapshot().phase == "done"
    out = job.result
    assert out.exact.status == "skipped" and set(out.kpis_by_plan()) == {LEARNED, COPILOT}
    store = RunStore(database)
    run_id = store_run_result(store, out)
    record = store.get_run(run_id)
    assert record.product_csv == METER and record.kpis == out.plan.kpis and record.agents == out.agents
    assert record.comparisons["copilot"] == out.copilot_plan.kpis
    assert record.comparisons["exact"] == {"status": "skipped", "message": out.exact.message, "kpis": None,
                                           "bound": None}
    assert OPTIMUM not in out.kpis_by_plan() and ExactSummary("x", "y").plan is None


class _FakeJob:
    """A job whose progress the test sets; counts the snapshots that copied the rewards."""

    def __init__(self):
        self.episode, self.copies = 0, 0

    def snapshot(self, rewards=True):
        r = [float(k) for k in range(self.episode)] if rewards else []
        self.copies += bool(rewards)
        return Progress("training", self.episode, 300, 1.0, None, r, r, r, False)


def test_the_live_curve_is_rebuilt_only_when_episodes_were_played():
    curve, job = LiveCurve(), _FakeJob()
    assert curve.figure(job) is None and curve.built == 0 and job.copies == 0   # nothing played: no chart
    job.episode = 3
    first = curve.figure(job)
    assert [len(t.y) for t in first.data] == [3, 3, 3] and curve.built == 1
    for _ in range(5):                                    # redraws with nothing new: the same figure, no copy
        assert curve.figure(job) is first
    assert curve.built == 1 and job.copies == 1
    job.episode = 7
    assert [len(t.y) for t in curve.figure(job).data] == [7, 7, 7] and curve.built == 2
    other = _FakeJob()                                    # another run, same count: its own curve
    other.episode = 7
    assert curve.figure(other) is not None and curve.built == 3
