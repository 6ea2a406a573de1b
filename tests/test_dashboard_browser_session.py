"""A browser's work kept on the server: edits, inputs and the latest result come back after a reload."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core.dashboard import browser_session as bs
from hrc_core.dashboard.app_state import AppState, csv_from_table
from hrc_core.dashboard.jobs import TrainingJob
from hrc_core.product import load_product
from hrc_core.settings import CellSettings
from hrc_core.store import RunStore
from hrc_core.training import TrainingSettings

DISK = (DATA / "hard_disk_drive.csv").read_bytes()


@pytest.fixture
def store(tmp_path):
    s = RunStore(f"sqlite:///{tmp_path / 'runs.sqlite'}")
    yield s
    s.close()


def edited(state: AppState, row: int, column: str, value: str):
    table = state.product.editor_table.copy()
    table.loc[row, column] = value
    return state.product.apply_edits(table)


def test_an_edit_survives_the_editor_being_drawn_afresh():
    state = AppState.new()
    assert edited(state, 4, "strength", "3") == []
    sha = state.product.product.sha256
    state.product.restart_editor()                 # the page was left and opened again
    again = state.product.editor_table
    assert again.loc[4, "strength"] == "3"
    assert state.product.apply_edits(again) == [] and state.product.product.sha256 == sha
    assert state.product.has_edits


def test_an_invalid_edit_survives_too_and_reset_brings_the_file_back():
    state = AppState.new()
    original = state.product.product.sha256
    problems = edited(state, 4, "strength", "strong")
    assert [(p.id, p.column) for p in problems] == [("5", "strength")]
    state.product.restart_editor()
    assert state.product.editor_table.loc[4, "strength"] == "strong"
    assert state.product.apply_edits(state.product.editor_table) == problems
    state.product.reset_edits()
    assert not state.product.has_edits and state.product.draft_problems == []
    assert state.product.product.sha256 == original


def test_a_reload_restores_the_edited_product_the_inputs_and_the_result(store):
    ss, qp = {}, {}
    state = bs.attach(ss, qp, store_factory=lambda: store)
    key = qp[bs.QUERY_KEY]
    assert len(key) >= 24 and ss[bs.KEY] == key
    state.product.upload(DISK, "hard_disk_drive.csv")
    edited(state, 2, "weight", "3")
    draft = state.product.draft_data
    assert b"3" in draft and draft != DISK
    state.inputs["social"] = 90
    job = TrainingJob(state.product.product, state.product.data, CellSettings(), TrainingSettings(episodes=3),
                      exact_seconds=0).start()
    assert job.join(60)
    state.result = job.result
    assert bs.persist(ss, store_factory=lambda: store) is None

    ss2 = {}
    again = bs.attach(ss2, {bs.QUERY_KEY: key}, store_factory=lambda: store)
    assert again is not state and ss2[bs.KEY] == key
    assert again.product.product.sha256 == state.product.product.sha256
    assert csv_from_table(again.product.editor_table) == draft
    assert again.product.base_data == DISK and again.product.has_edits
    assert again.inputs["social"] == 90
    assert again.result.plan.to_json() == state.result.plan.to_json()
    assert again.result.copilot_plan.kpis == state.result.copilot_plan.kpis
    assert again.result.agents == state.result.agents


def test_an_unknown_or_malformed_key_gives_a_fresh_session_with_a_new_key(store):
    for given in ("x" * 30, "../../etc", ""):
        ss, qp = {}, {bs.QUERY_KEY: given}
        state = bs.attach(ss, qp, store_factory=lambda: store)
        assert qp[bs.QUERY_KEY] != given and state.product.product.name == "electric_meter"


def test_nothing_is_written_while_nothing_changes(store, monkeypatch):
    ss, qp = {}, {}
    bs.attach(ss, qp, store_factory=lambda: store)
    assert bs.persist(ss, store_factory=lambda: store) is None     # a new session is written at once
    calls = []
    monkeypatch.setattr(bs, "save", lambda *a, **k: calls.append(a))
    bs.persist(ss, store_factory=lambda: store)
    assert calls == []
    ss[bs.STATE].inputs["economic"] = 10
    bs.persist(ss, store_factory=lambda: store)
    assert len(calls) == 1


def test_a_database_that_fails_is_a_message_not_a_traceback():
    ss, qp = {}, {}
    def broken():
        raise OSError("disk full")
    bs.attach(ss, qp, store_factory=broken)
    ss[bs.STATE].inputs["economic"] = 10
    assert "could not be saved" in bs.persist(ss, store_factory=broken)
