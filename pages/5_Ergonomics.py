"""Ergonomics page: joint angles (or keypoints) to a risk per task, then into the product's ergonomic_risk."""
import pandas as pd
import streamlit as st

import page_session
from hrc_gate import require_password

from hrc_core import ergonomics as E
from hrc_core.dashboard.app_state import DATA_DIR, AppState, problem_rows
from hrc_core.dashboard.ergonomics_state import ErgonomicsState
from hrc_core.errors import Problem
from hrc_core.dashboard.markdown import md
from hrc_core.dashboard.kpi_info import count
from hrc_core.dashboard.plots import RULES_LINE, cumulative_verdict_figure, ergonomic_heatmap_figure
from hrc_core.product import ProductError, spreadsheet_safe_csv

st.set_page_config(page_title="Ergonomics · HRC planner", layout="wide")
require_password()
state: AppState = page_session.state()
slot = state.product

# The page's own data (kept across reruns and page changes; widget state is not)
erg: ErgonomicsState = st.session_state.setdefault("ergonomics", ErgonomicsState())

KINDS = {"angles": "Angles CSV (one row per task)", "keypoints": "Keypoint CSV (one row per frame or task)"}
UPLOAD_MB = 2  # the server's limit (.streamlit/config.toml, server.maxUploadSize)


def show_problems(problems: list[Problem], key: str) -> None:
    st.dataframe(pd.DataFrame(problem_rows(problems)), hide_index=True, key=key,
                 column_config={"row (id)": st.column_config.TextColumn("row (task or row N)")})


st.title("Ergonomics")
st.markdown("The person's joint angles in each task (how far the shoulders and elbows are raised or turned) "
            "and the load they carry give a posture risk per body part and task, Low, Medium or High, and a "
            "verdict per body part over the whole cycle. The risk per task can then go into the current "
            "product's ergonomic_risk column.")

# ---------------------------------------------------------------- input
left, right = st.columns([3, 2])
with right:
    kind = st.radio("File", list(KINDS), format_func=KINDS.get, key="erg_kind",
                    help="Angles: one row per task: the task (the component's id or name), its duration in "
                         "seconds, and per body part the angles x and y in degrees and the load in % of the "
                         "person's maximum force; an optional name column names each task's component. "
                         "Keypoints: the shoulder, elbow, wrist and hip as the front and the two side cameras "
                         "see them; the angles are worked out from them.")
    aggregate, mirrored = "median", False
    if kind == "keypoints":
        aggregate = st.selectbox("A task's angle over its frames", ["median", "mean"], key="erg_aggregate",
                                 help="The median is robust to a pose detector's jitter.")
        mirrored = st.checkbox("The side cameras' images are mirrored", key="erg_mirrored",
                               help="Unticked: the camera on the operator's left sees them face the "
                                    "image's left edge, the right camera its right edge.")
    cycle_time = st.number_input("Cycle time (s)", min_value=0.0, value=float(erg.cycle_time), step=1.0,
                                 key="erg_cycle_time",
                                 help="The whole cycle, at least the sum of the tasks' durations; the time "
                                      "in no task counts as low-risk time. The sample standing fan: 35 s.")
    erg.cycle_time = float(cycle_time)
with left:
    uploaded = st.file_uploader(f"Upload the {kind} file (CSV, UTF-8, at most {UPLOAD_MB} MB)", type=["csv"],
                                key="erg_upload",
                                help="A refused file leaves what was loaded before as it was.")
    if uploaded is not None:
        erg.upload((uploaded.file_id, kind, aggregate, mirrored), uploaded.getvalue(), uploaded.name, kind,
                   aggregate, mirrored)
    else:
        erg.upload_cleared()

if erg.problems:
    kept = (f" What was loaded before (**{md(erg.name)}**) is kept." if erg.rows is not None else "")
    st.error(f"**{md(erg.refused)}** was refused ({count(len(erg.problems), 'problems')}).{kept}")
    show_problems(erg.problems, "erg_upload_problems")

SAMPLE = "standing_fan_angles.csv"
with left:
    st.download_button("Download the sample angles file (CSV)", (DATA_DIR / SAMPLE).read_bytes(), file_name=SAMPLE,
                       mime="text/csv", key="erg_sample", on_click="ignore",
                       help="A standing fan's five tasks (cycle time 35 s), the columns an angles file needs. "
                            "Its tasks are numbered 1 to 5, not named: applied to a product they would be its "
                            "components 1 to 5.")

rows = erg.rows
if rows is None:
    st.info("Upload an angles or keypoint file to see the risks; the sample above shows the columns "
            "(a standing fan, 5 tasks, cycle time 35 s).")
    st.stop()

# ---------------------------------------------------------------- assessment
total = sum(r.duration for r in rows)
st.caption(f"Loaded **{md(erg.name)}** ({md(erg.kind)}): {count(len(rows), 'tasks')}, {total:g} s of tasks.")
result = erg.assessment()
if result is None:
    st.error("The risks cannot be computed with this cycle time; the loaded file is kept.")
    show_problems(erg.assess_problems, "erg_assess_problems")
    st.stop()

st.subheader("Risk per task and body part")
st.plotly_chart(ergonomic_heatmap_figure(result), key="erg_heatmap")
st.caption("Each cell: the body part's risk in that task, from its posture (the two angles) and the load it "
           "carries. The last column is the task's level, its worst body part's: the value for the product. "
           "Hover a cell for its angles and load.")

st.subheader("Cumulative risk per body part")
st.plotly_chart(cumulative_verdict_figure(result), key="erg_cumulative")
st.caption("Shares of the cycle time at each risk (a task between two levels counts partly to each). "
           + RULES_LINE)

stem = erg.file_stem
d1, d2, _ = st.columns(3)
d1.download_button("Download the risks (CSV)", E.risks_csv(result), file_name=f"{stem}-risks.csv",
                   mime="text/csv", key="erg_download_risks", on_click="ignore",
                   help="One row per task: per body part the cell, posture and risk after load, "
                        "then the task's ergonomic_risk.")
d2.download_button("Download the cumulative risks (CSV)", E.cumulative_csv(result),
                   file_name=f"{stem}-cumulative.csv", mime="text/csv", key="erg_download_cumulative",
                   on_click="ignore")

# ---------------------------------------------------------------- into the product
st.subheader("Into the product's ergonomic risk")
p = slot.product
if p is None:
    st.info("Open a product on the Product page to apply these risks to it.")
    st.stop()
applied = erg.applied_message(p)   # until another product is opened
if applied:
    st.success(applied)
    if slot.undo_label == erg.apply_label and st.button("Undo this apply", key="erg_undo", shortcut="Ctrl+Z",
                                                       help="The product goes back to what it was before."):
        erg.undo_apply(slot)
        page_session.save()
        st.rerun()
try:
    preview = erg.preview(p)
except ProductError as exc:    # not expected: the ids were filtered, the levels are the module's
    st.error("The risks cannot be applied to this product.")
    show_problems(exc.problems, "erg_apply_problems")
    st.stop()
levels, applicable, not_applied, changes = preview.levels, preview.applicable, preview.not_applied, preview.changes

names = {c.id: c.name for c in p.components}
how = {"name": "by its name", "id and name": "by its id, and the file's name agrees",
       "id": "by its id only (the file names no component)"}
st.markdown(f"Current product: **{md(p.name)}**, {p.n} components ({md(slot.source)}). "
            f"{len(applicable)} of the file's {count(len(levels), 'tasks')} are matched to its components; "
            f"{count(len(changes), 'components')} would change.")
if preview.matches:
    new_of = {cid: (old, new) for cid, old, new in changes}
    st.dataframe(pd.DataFrame([{"task": t, "component": m.component, "its name": names[m.component],
                                "matched": how[m.how], "now": new_of.get(m.component, ("",))[0] or "(the same)",
                                "new": levels[t]} for t, m in preview.matches.items()]),
                 hide_index=True, key="erg_preview")
if applicable and not changes:
    st.info("The product already has these levels: nothing to change.")
unchecked = preview.unchecked
if unchecked and changes:
    st.warning(f"The file names {count(len(unchecked), 'tasks')} by number only ({md(', '.join(unchecked[:8]))}"
               f"{', ...' if len(unchecked) > 8 else ''}): they are matched to the components of those ids, but "
               f"nothing in the file says it is for **{md(p.name)}**. Check the names in the table above; a name "
               f"column in the file lets the page check them.")
if not_applied:
    st.warning(f"{count(len(not_applied), 'tasks')} of the file match no component of **{md(p.name)}** and "
               f"are not applied: the file may be for another product.")
    st.dataframe(pd.DataFrame([{"task (not applied)": t, "level": levels[t], "why": preview.why_not[t]}
                               for t in not_applied]), hide_index=True, key="erg_not_applied")
if slot.draft_problems:
    st.warning(f"The Product page's editor holds a table with {count(len(slot.draft_problems), 'problems')}, not "
               f"yet valid. Applying starts the editor afresh from the valid product with the new risks "
               f"(Undo brings the table back); download the unfinished table to keep a copy.")
    st.download_button("Download the unfinished table (CSV)", spreadsheet_safe_csv(slot.draft_data),
                       file_name=f"{p.name}-draft.csv",
                       mime="text/csv", key="erg_download_draft", on_click="ignore")
confirmed = True
if (not_applied or unchecked) and changes:   # the file may be for another product: a person says so
    doubt = (f"{count(len(not_applied), 'tasks')} of the file match none of its components" if not_applied
             else f"the file names its tasks by number only")
    confirmed = st.checkbox(f"Yes, these are {md(p.name)}'s components: apply the {count(len(applicable), 'tasks')} "
                            f"matched, although {doubt}", key="erg_confirm_partial")
if st.button(f"Apply {count(len(changes), 'changes')} to {md(p.name)}", key="erg_apply", type="primary",
             disabled=not changes or not confirmed,
             help="Only the ergonomic_risk of the components listed above changes; Undo takes it back."
                  + ("" if confirmed else " Tick the confirmation first: the file does not show it is for "
                                          "this product.")):
    problems = erg.apply(slot, changes)
    if problems:
        st.error("The product was not changed.")
        show_problems(problems, "erg_set_problems")
    else:
        page_session.save()
        st.rerun()
