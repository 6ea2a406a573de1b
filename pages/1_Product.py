"""Product page: open a case study or upload a CSV, edit it, see its problems and its graph."""
import pandas as pd
import streamlit as st

import page_session
from hrc_gate import require_password

from hrc_core.dashboard.app_state import (CASE_STUDIES, COLUMN_GUIDE, COLUMN_HELP, DATA_DIR, DIFFICULTY_LINE,
                                           TIME_FACTORS_LINE, AppState, duration_example, highlighted_problem_rows,
                                           problem_rows, table_from_editor)
from hrc_core.dashboard.kpi_info import count
from hrc_core.dashboard.markdown import md
from hrc_core.dashboard.plots import product_graph_figure
from hrc_core.product import (CLASS_NAMES, MAX_BYTES, difficulty_classes, DifficultyWeights, Thresholds,
                              spreadsheet_safe_csv)

st.set_page_config(page_title="Product · HRC planner", layout="wide")
require_password()
state: AppState = page_session.state()
slot = state.product

st.title("Product")

# ---------------------------------------------------------------- open or upload
left, right = st.columns(2)
with left:
    label = st.selectbox("Case study", list(CASE_STUDIES), key="case_study",
                         help="The products shipped with the planner.")
    if st.button("Open this case study", key="open_case"):
        had_edits = slot.has_edits
        slot.open_case_study(label)
        st.toast(f"Opened {label}" + (" (Undo, below the table, brings your edits back)" if had_edits else ""))
with right:
    uploaded = st.file_uploader(f"Or upload a product table (CSV, at most {MAX_BYTES // 1_000_000} MB)",
                                key="upload", type=["csv"],
                                help="One row per component, columns as in the template. "
                                     "A refused file leaves the current product unchanged.")
    if uploaded is not None:
        slot.upload(uploaded.getvalue(), uploaded.name, key=uploaded.file_id)
    elif slot.upload_key is not None:
        slot.clear_upload()

if slot.pending_upload is not None:      # a valid file would replace an edited draft: ask first
    _, pending_name = slot.pending_upload
    with st.container(border=True):
        st.warning(f"**{md(pending_name)}** is a valid product table. Opening it replaces the table you have "
                   f"edited{' (it has problems, not yet fixed)' if slot.draft_problems else ''}. "
                   f"Replace your edits with it?")
        a1, a2, a3 = st.columns([1, 1, 1])
        if a1.button(f"Replace my edits with {md(pending_name)}", key="confirm_upload", type="primary"):
            slot.confirm_upload()
            st.rerun()
        if a2.button("Keep my edits", key="keep_draft"):
            slot.keep_draft()
            st.rerun()
        a3.download_button("Download my edited table first (CSV)", spreadsheet_safe_csv(slot.draft_data),
                           file_name=f"{slot.base_name}-edited.csv", mime="text/csv", key="download_draft_first",
                           on_click="ignore")
if slot.upload_note and not slot.upload_problems:
    st.info(f"{md(slot.upload_name)}: {md(slot.upload_note)}")
if slot.upload_problems:
    st.error(f"**{md(slot.upload_name)}** was refused ({count(len(slot.upload_problems), 'problems')}); "
             f"the current product is unchanged.")
    st.dataframe(pd.DataFrame(problem_rows(slot.upload_problems)), hide_index=True,
                 key="upload_problems_table")
    if slot.upload_data and st.button("Open the refused file in the editor to fix it", key="edit_refused"):
        if slot.edit_refused_upload():
            st.rerun()
        st.error("The file is not a readable table; it cannot be edited here.")

# ---------------------------------------------------------------- the editor
p = slot.product
st.subheader("Component table")
status = st.container()
editor_key = f"editor-{slot.editor_version}"
if editor_key not in st.session_state:  # drawn afresh (page change, reload): start from the draft, edits kept
    slot.restart_editor()
# The problems column is written by a Styler from the recorded edits over data that stays the same: changed data
# would give the grid a new identity and drop the user's pending edits.
shown, notes_column = slot.editor_grid(st.session_state.get(editor_key))
config = {c: st.column_config.TextColumn(c, help=COLUMN_HELP.get(c, "An extra column (kept, not used)."))
          for c in slot.base_table.columns}
config[notes_column] = st.column_config.TextColumn(
    notes_column, disabled=True, width="medium",
    help="The row's problems (read-only, not part of the table): the bad column and what is wrong.")
edited = st.data_editor(shown, key=editor_key, num_rows="dynamic",
                        hide_index=True, column_config=config, width="stretch")
table = table_from_editor(edited, notes_column)
problems = slot.apply_edits(table)
p = slot.product
with status:
    if problems:
        st.error(f"The table has {count(len(problems), 'problems')}. Until they are fixed the Plan page uses "
                 f"the last valid version ({md(p.name)}, {p.n} components).")
        st.dataframe(pd.DataFrame(problem_rows(problems)), hide_index=True, key="draft_problems_table")
        marked = highlighted_problem_rows(table, problems)
        if marked is not None:
            st.caption("The rows with problems, the bad cells marked:")
            st.dataframe(marked, hide_index=True, key="draft_problem_cells")
    else:
        counts = pd.Series([CLASS_NAMES[c] for c in difficulty_classes(p, DifficultyWeights(), Thresholds())])
        cls = ", ".join(f"{counts.eq(n).sum()} {n}" for n in CLASS_NAMES)
        order = "explicit precedence" if p.uses_precedence else f"{max(p.levels)} levels"
        st.success(f"**{md(p.name)}** is valid: {p.n} components, {order}, difficulty {cls} "
                   f"({md(slot.source)}).")
page_session.save()  # edits, uploads and opened products survive a reload

d1, d2, d3, d4 = st.columns([1, 1, 1, 1])
d1.download_button("Download this table (CSV)", spreadsheet_safe_csv(slot.draft_data), file_name=f"{p.name}.csv", mime="text/csv",
                   key="download_table", on_click="ignore",
                   help="The table as it is in the editor, problems included.")
d2.download_button("Download the template (CSV)", (DATA_DIR / "template.csv").read_bytes(),
                   file_name="template.csv", mime="text/csv", key="download_template", on_click="ignore")
if slot.has_edits and d3.button("Discard my edits", key="reset_edits",
                                help="Edits are kept across pages and reloads until another product is opened "
                                     "or they are discarded here: back to the opened file."):
    slot.reset_edits()
    st.rerun()
if slot.undo_label and d4.button(f"Undo {md(slot.undo_label)}", key="undo", shortcut="Ctrl+Z",
                                 help="Takes back the last change: an edit, an opened or uploaded file, discarded "
                                      "edits, ergonomic risks applied (one at a time, the last 30; a reload "
                                      "forgets them). The editor starts again from the table as it was."):
    undone = slot.undo()
    page_session.save()
    st.toast(f"Undone: {md(undone)}")
    st.rerun()

with st.expander("Column guide: what each column means, its scale and an example"):
    st.dataframe([{"column": c, "what it is": what, "scale": scale, "example": example}
                  for c, what, scale, example in COLUMN_GUIDE], hide_index=True, key="column_guide",
                 column_config={"what it is": st.column_config.TextColumn(width="large")})
    st.caption(DIFFICULTY_LINE)
    st.caption(TIME_FACTORS_LINE)
    example = duration_example(p)
    if example:
        st.caption(example)

# ---------------------------------------------------------------- the graph
st.subheader("Liaison graph")
colour = st.radio("Colour components by", ["level", "difficulty"], horizontal=True, key="colour_by",
                  format_func={"level": "level", "difficulty": "difficulty class"}.get)
if problems:      # the graph is the last valid version's: not drawn as if it were the table above
    st.warning(f"The table above has problems, so it has no graph yet. The graph below is of the last valid "
               f"version ({md(p.name)}, {p.n} components), which the Plan page uses.")
    graph_box = st.expander("The last valid version's graph")
else:
    graph_box = st.container()
with graph_box:
    st.plotly_chart(product_graph_figure(p, colour), key="product_graph")
st.caption("Levels follow the connections from the base (level 1): the highest level comes off first. "
           "Hover a component for its values.")
