"""Ergonomics page: joint angles (or keypoints) to a risk per task, then into the product's ergonomic_risk."""
import pandas as pd
import streamlit as st

import page_session
from hrc_gate import require_password

from hrc_core import ergonomics as E
from hrc_core.dashboard.app_state import AppState, problem_rows
from hrc_core.dashboard.ergonomics_state import ErgonomicsState
from hrc_core.errors import Problem
from hrc_core.dashboard.markdown import md
from hrc_core.dashboard.plots import cumulative_verdict_figure, ergonomic_heatmap_figure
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
st.markdown("The person's joint angles per task give an ergonomic risk per body part and task "
            "(thesis chapter 6: posture tables 6.1 and 6.2, load table 6.3, the five rules of §6.4.1). "
            "The risk per task can then go into the current product's `ergonomic_risk` column.")

# ---------------------------------------------------------------- input
left, right = st.columns([3, 2])
with right:
    kind = st.radio("File", list(KINDS), format_func=KINDS.get, key="erg_kind",
                    help="Angles: task, duration, and per body part x, y (degrees) and load (%MVC). "
                         "Keypoints: the shoulder, elbow, wrist and hip seen by the front and the two "
                         "side cameras; the angles follow by eq. 6.1. See docs/ergonomics.md.")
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
                                      "in no task counts as low-risk time. The thesis's standing fan: 35 s.")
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
    st.error(f"**{md(erg.refused)}** was refused ({len(erg.problems)} problem(s)).{kept}")
    show_problems(erg.problems, "erg_upload_problems")

rows = erg.rows
if rows is None:
    st.info("Upload an angles or keypoint file to see the risks. A sample: `data/standing_fan_angles.csv` "
            "(the thesis's standing fan, 5 tasks, cycle time 35 s).")
    st.stop()

# ---------------------------------------------------------------- assessment
total = sum(r.duration for r in rows)
st.caption(f"Loaded **{md(erg.name)}** ({md(erg.kind)}): {len(rows)} task(s), {total:g} s of tasks.")
result = erg.assessment()
if result is None:
    st.error("The risks cannot be computed with this cycle time; the loaded file is kept.")
    show_problems(erg.assess_problems, "erg_assess_problems")
    st.stop()

st.subheader("Risk per task and body part")
st.plotly_chart(ergonomic_heatmap_figure(result), key="erg_heatmap")
st.caption("Each cell: the body part's risk after load (posture from Tables 6.1/6.2, then Table 6.3 with "
           "the load). The last column is the task's level, its worst body part's. Hover for the angles, "
           "the table cell and the load.")

st.subheader("Cumulative risk per body part")
st.plotly_chart(cumulative_verdict_figure(result), key="erg_cumulative")
st.caption("Shares of the cycle time at each risk (weighted by the fuzzy degrees; idle time counts as low). "
           "Rules of §6.4.1: 1 no High and Medium > 50 % → Medium; 2 no High and Low > 50 % → Low; "
           "3 High > 20 % → High; 4 High in (0, 20 %] and Low > 50 % → Minor; 5 High in (0, 20 %] "
           "and Low < 50 % → Medium.")

stem = erg.file_stem
d1, d2, _ = st.columns([1, 1, 2])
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
try:
    preview = erg.preview(p)
except ProductError as exc:    # not expected: the ids were filtered, the levels are the module's
    st.error("The risks cannot be applied to this product.")
    show_problems(exc.problems, "erg_apply_problems")
    st.stop()
levels, applicable, not_applied, changes = preview.levels, preview.applicable, preview.not_applied, preview.changes

names = {c.id: c.name for c in p.components}
st.markdown(f"Current product: **{md(p.name)}**, {p.n} components ({md(slot.source)}). "
            f"{len(applicable)} of the {len(levels)} task(s) are components of it; "
            f"{len(changes)} would change.")
if changes:
    st.dataframe(pd.DataFrame([{"id": cid, "old": old, "new": new, "component": names[cid]}
                               for cid, old, new in changes]), hide_index=True, key="erg_preview")
elif applicable:
    st.info("The product already has these levels: nothing to change.")
if not_applied:
    st.warning(f"{len(not_applied)} task(s) are not components of **{md(p.name)}** and are not applied: the "
               f"file may be for another product. Applying the others needs a confirmation.")
    st.dataframe(pd.DataFrame([{"task (not applied)": t, "level": levels[t],
                                "why": f"no component with id {t!r} in {p.name}"} for t in not_applied]),
                 hide_index=True, key="erg_not_applied")
if slot.draft_problems:
    st.warning(f"The Product page's editor holds a table with {len(slot.draft_problems)} problem(s), not "
               f"yet valid. Applying starts the editor afresh from the valid product with the new risks; "
               f"download the unfinished table first to keep it.")
    st.download_button("Download the unfinished table (CSV)", spreadsheet_safe_csv(slot.draft_data),
                       file_name=f"{p.name}-draft.csv",
                       mime="text/csv", key="erg_download_draft", on_click="ignore")
confirmed = True
if not_applied and changes:   # the file may be for another product: apply only when a person says so
    confirmed = st.checkbox(f"Yes, apply the {len(applicable)} matching task(s) to {md(p.name)} although "
                            f"{len(not_applied)} task(s) of the file are not its components",
                            key="erg_confirm_partial")
if st.button(f"Apply {len(changes)} change(s) to {md(p.name)}", key="erg_apply", type="primary",
             disabled=not changes or not confirmed,
             help="Only the ergonomic_risk of the components listed above changes."
                  + ("" if confirmed else " Tick the confirmation first: some tasks do not match.")):
    problems = erg.apply(slot, changes)
    if problems:
        st.error("The product was not changed.")
        show_problems(problems, "erg_set_problems")
    else:
        page_session.save()
        st.rerun()
