"""What one dashboard session holds: :class:`AppState`, and every name the pages import beside it.

Pure Python (no Streamlit): the pages keep one :class:`AppState` in their
session state and call it; the tests drive it directly. It holds

* the product (:class:`~.product_slot.ProductSlot`): the last *valid* product
  (what the Plan page uses), the table the editor starts from, and the
  problems of the current draft or of the last refused upload. A refused
  upload or an invalid edit never replaces the valid product;
* the Plan page's inputs (:mod:`.plan_inputs`; widget state does not survive
  a page change);
* the training job running for this session and the last finished run.

The small conversions the pages need live in their own modules and are
re-exported here, so that ``from hrc_core.dashboard.app_state import ...``
keeps working: :mod:`.product_guide` (case studies, the column guide),
:mod:`.product_table` (CSV <-> table, problems shown), :mod:`.editor_grid`
(the grid's problems column), :mod:`.product_slot`, :mod:`.plan_inputs`,
:mod:`.plan_result` (the lines about a run's result), :mod:`.kpi_display`
(KPI cards and tables) and :mod:`.run_history` (stored runs reopened and
listed).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .editor_grid import (PROBLEMS_COLUMN, editor_frame, grid_after_edits, grid_styler, problems_column_name,
                          row_problem_notes, table_from_editor)
from .kpi_display import CARDS_PER_ROW, KpiCard, card_rows, kpi_cards, kpi_table
from .plan_inputs import (CYCLE_WEIGHT_HELP, DEFAULT_EXACT_SECONDS, DISTURBANCE_CHOICES, DISTURBANCES_HELP,
                          OBJECTIVE_HELP, SETTING_HELP, SETTING_LABELS, default_inputs, settings_from_inputs,
                          weights_from_inputs)
from .plan_result import disturbance_line, result_notes, result_staleness, training_caption
from .product_guide import (CASE_STUDIES, COLUMN_GUIDE, COLUMN_HELP, DATA_DIR, DIFFICULTY_LINE, SAMPLE,
                            TIME_FACTORS_LINE, duration_example)
from .product_slot import UNDO_DEPTH, ProductSlot, Snapshot
from .product_table import (BAD_CELL_STYLE, csv_from_table, highlighted_problem_rows, problem_cells, problem_rows,
                            table_from_csv)
from .run_history import (PLAN_PAGE, ReopenedRun, RunDetail, episodes_text, filter_runs, reopen_run, run_details,
                          run_groups, run_label, run_rows, same_importances)

__all__ = [
    "AppState",
    # product_guide
    "CASE_STUDIES", "COLUMN_GUIDE", "COLUMN_HELP", "DATA_DIR", "DIFFICULTY_LINE", "SAMPLE", "TIME_FACTORS_LINE",
    "duration_example",
    # product_table
    "BAD_CELL_STYLE", "csv_from_table", "highlighted_problem_rows", "problem_cells", "problem_rows",
    "table_from_csv",
    # editor_grid
    "PROBLEMS_COLUMN", "editor_frame", "grid_after_edits", "grid_styler", "problems_column_name",
    "row_problem_notes", "table_from_editor",
    # product_slot
    "UNDO_DEPTH", "ProductSlot", "Snapshot",
    # plan_inputs
    "CYCLE_WEIGHT_HELP", "DEFAULT_EXACT_SECONDS", "DISTURBANCE_CHOICES", "DISTURBANCES_HELP", "OBJECTIVE_HELP",
    "SETTING_HELP", "SETTING_LABELS", "default_inputs", "settings_from_inputs", "weights_from_inputs",
    # plan_result
    "disturbance_line", "result_notes", "result_staleness", "training_caption",
    # kpi_display
    "CARDS_PER_ROW", "KpiCard", "card_rows", "kpi_cards", "kpi_table",
    # run_history
    "PLAN_PAGE", "ReopenedRun", "RunDetail", "episodes_text", "filter_runs", "reopen_run", "run_details",
    "run_groups", "run_label", "run_rows", "same_importances",
]


@dataclass
class AppState:
    """Everything one browser session holds (kept in Streamlit's session state by the pages)."""

    product: ProductSlot = field(default_factory=ProductSlot)
    inputs: dict = field(default_factory=default_inputs)
    job: object = None
    """The :class:`hrc_core.dashboard.jobs.TrainingJob` of this session (running or finished), or None."""
    result: object = None
    """The last finished :class:`hrc_core.dashboard.jobs.RunResult` of this session, or None."""
    last_error: str | None = None
    """Why this session's last run failed, shown until the next run starts."""
    reopened: dict = field(default_factory=dict)
    """Stored runs this session reopened, by id (the last few, so the History page need not reparse)."""
    tradeoff: dict | None = None
    """The Trade-offs page's chosen point: ``{"study": its study folder, "row": its row key}`` (kept with the
    session, so that a reload or the link in another tab shows the same point), or None."""

    REOPENED_KEEP = 4

    def remember_run(self, run: "ReopenedRun") -> None:
        self.reopened[run.id] = run
        while len(self.reopened) > self.REOPENED_KEEP:
            self.reopened.pop(next(iter(self.reopened)))

    @classmethod
    def new(cls) -> "AppState":
        state = cls()
        state.product.open_case_study(SAMPLE)
        return state
