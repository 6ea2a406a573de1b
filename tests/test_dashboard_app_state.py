"""hrc_core.dashboard.app_state without Streamlit: the session, and the names it re-exports for the pages.

The helpers it re-exports have their own tests: test_dashboard_product_table.py, test_dashboard_editor_grid.py,
test_dashboard_product_slot.py, test_dashboard_plan_inputs.py, test_dashboard_plan_result.py,
test_dashboard_kpi_display.py, test_dashboard_run_history.py.
"""
from __future__ import annotations

import importlib

from hrc_core.dashboard import app_state
from hrc_core.dashboard.app_state import SAMPLE, AppState


def test_every_name_app_state_exports_is_its_home_modules_own():
    assert len(app_state.__all__) == len(set(app_state.__all__))
    for name in app_state.__all__:
        value = getattr(app_state, name)
        home = getattr(value, "__module__", None)
        if home and home.startswith("hrc_core.dashboard.") and callable(value):
            assert getattr(importlib.import_module(home), name) is value, name
    assert not hasattr(app_state, "field_doc")


def test_a_new_session_opens_the_sample_and_keeps_the_last_reopened_runs():
    state = AppState.new()
    assert state.product.product is not None and state.product.source == f"case study: {SAMPLE}"

    class Run:
        def __init__(self, id):
            self.id = id

    for i in range(AppState.REOPENED_KEEP + 2):
        state.remember_run(Run(i))
    assert list(state.reopened) == list(range(2, AppState.REOPENED_KEEP + 2))
