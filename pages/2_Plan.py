"""Plan page: importances and settings in, one button trains, the plan and its comparisons out."""
import streamlit as st

from hrc_gate import require_password
from hrc_core import plots
from hrc_core.app_state import (CYCLE_WEIGHT_HELP, OBJECTIVE_HELP, AppState, field_doc, kpi_cards, kpi_table,
                                settings_from_inputs, training_caption, weights_from_inputs)
from hrc_core.jobs import COPILOT, LEARNED, OPTIMUM, TrainingJob
from hrc_core.markdown import md
from hrc_core.report import html_report
from hrc_core.settings import OBJECTIVES, OUTCOME_MODELS, SKILLS, CellSettings
from hrc_core.store import open_store
from hrc_core.training import EXPLORATIONS, TrainingSettings

st.set_page_config(page_title="Plan · HRC planner", layout="wide")
require_password()
if "hrc" not in st.session_state:
    st.session_state["hrc"] = AppState.new()
state: AppState = st.session_state["hrc"]
product = state.product.product

st.title("Plan")
st.caption(f"Product: **{md(product.name)}**, {product.n} components ({md(state.product.source)}).")
if state.product.draft_problems:
    st.warning(f"The product table has {len(state.product.draft_problems)} problem(s); "
               "planning uses its last valid version. Fix them on the Product page.")

# widget state does not survive a page change: the inputs live in AppState
for k, v in state.inputs.items():
    if k not in st.session_state:
        st.session_state[k] = v

# ---------------------------------------------------------------- importances
left, right = st.columns([3, 2])
with left:
    st.subheader("What matters")
    st.slider("Economic importance", 0, 100, key="economic",
              help="Drives the weight of time and tool changes in the reward.")
    st.slider("Social importance", 0, 100, key="social",
              help="Drives the weight of the person's exposure to hazardous substances and ergonomic risk.")
    st.slider("Environmental importance", 0, 100, key="environmental",
              help="Drives the weight of part quality and the cobot's energy use.")
    with st.expander("More settings (defaults are documented)"):
        c1, c2 = st.columns(2)
        c1.selectbox("Skill level of the person", SKILLS, key="skill", help=field_doc(CellSettings, "skill"))
        c1.number_input("Training episodes", 1, 100_000, step=50, key="episodes",
                        help=field_doc(TrainingSettings, "episodes"))
        c1.selectbox("Exploration", EXPLORATIONS, key="exploration",
                     help=field_doc(TrainingSettings, "exploration"))
        c1.number_input("Initial exploration rate ε", 0.0, 1.0, step=0.05, key="epsilon",
                        help=field_doc(TrainingSettings, "epsilon"))
        c1.number_input("ε decay per episode", 0.5, 1.0, step=0.005, format="%.3f", key="epsilon_decay",
                        help=field_doc(TrainingSettings, "epsilon_decay"))
        c2.selectbox("Outcome model", OUTCOME_MODELS, key="outcome_model",
                     help=field_doc(CellSettings, "outcome_model"))
        c2.checkbox("Variable times", key="variable_times", help=field_doc(CellSettings, "variable_times"))
        c2.checkbox("Cobot failures", key="failures", help=field_doc(CellSettings, "failures"))
        c2.number_input("Seed", 0, 2**31 - 1, step=1, key="seed", help=field_doc(TrainingSettings, "seed"))
        c1.selectbox("Objective", OBJECTIVES, key="objective", help=OBJECTIVE_HELP)
        c1.checkbox("Set the cycle weight myself", key="own_cycle_weight", help=CYCLE_WEIGHT_HELP)
        c1.number_input("Cycle weight (cost of one unit of cycle time)", 0.0, 10_000.0, step=0.5,
                        key="cycle_weight", help=CYCLE_WEIGHT_HELP,
                        disabled=not st.session_state["own_cycle_weight"] or st.session_state["objective"] != "cycle")
        c1.caption("Cycle weight: how much one unit of cycle time costs against one unit of quality.")
        c2.number_input("Exact optimum: time limit (s)", 0.0, 120.0, step=5.0, key="exact_seconds",
                        help="The exact optimum is computed beside the learned plan for the crisp model "
                             "without variable times or failures, when the exact planner is installed. "
                             "0 skips it.")
for k in state.inputs:
    state.inputs[k] = st.session_state[k]

with right:
    try:
        weights = weights_from_inputs(state.inputs)
        st.plotly_chart(plots.pillar_donut(weights), key="donut")
        weights_error = None
    except ValueError as exc:
        weights_error = str(exc)
        st.error(f"The importances cannot be used: {weights_error}.")

# ---------------------------------------------------------------- training
job: TrainingJob | None = state.job
if job is not None and job.finished:
    if job.outcome is not None:
        state.outcome = job.outcome
    state.last_error = job.error
    state.job = None
running = state.job is not None
if state.last_error:
    st.error(f"The last run failed: {md(state.last_error)}")

if st.button("Train and plan", type="primary", disabled=running or weights_error is not None, key="train"):
    try:
        cell_settings, training_settings = settings_from_inputs(state.inputs)
    except ValueError as exc:
        st.error(f"The settings cannot be used: {md(exc)}")
    else:
        store, store_error = None, None
        try:
            store = open_store()
        except Exception as exc:  # noqa: BLE001 - the run goes on without history
            store_error = f"the history database could not be opened, so this run is not kept: {exc}"
        state.last_error = None
        state.job = TrainingJob(product, state.product.data, cell_settings, training_settings, store=store,
                                exact_seconds=float(state.inputs["exact_seconds"]),
                                store_error=store_error).start()
        st.rerun()  # redraw with the button disabled and the progress panel


# How often the progress line redraws during training (benchmarks/app_latency.py measures it), and
# how often the live reward curve does: a plotly redraw costs the browser and the server far more
# than the progress line, and training shares the two cores with both.
PROGRESS_SECONDS = 0.25
CURVE_SECONDS = 1.0


def progress_panel():
    job = state.job
    if job is None:
        return
    snap = job.snapshot(rewards=False)
    st.progress(snap.fraction, text=snap.text())
    if st.button("Stop training", disabled=snap.stop_requested or snap.phase != "training", key="stop"):
        job.stop()
    if job.finished:
        st.rerun()


def curve_panel():
    job = state.job
    if job is None:
        return
    snap = job.snapshot()
    st.plotly_chart(plots.reward_curves_figure(snap.rewards_human, snap.rewards_cobot, snap.rewards_total,
                                               snap.episodes, "Reward per episode (live)"), key="live_curve")


if running:
    st.fragment(run_every=PROGRESS_SECONDS)(progress_panel)()
    st.fragment(run_every=CURVE_SECONDS)(curve_panel)()

# ---------------------------------------------------------------- the result
outcome = state.outcome
if outcome is None:
    if not running:
        st.info("Set the importances, then press **Train and plan**.")
    st.stop()

st.divider()
st.header("Result")
st.caption(training_caption(md(outcome.product.name), outcome.plan.training, outcome.stopped, outcome.run_id))
if outcome.store_error:
    st.warning(md(outcome.store_error))
if outcome.plan_problems:
    st.warning("The plan did not pass validation: " + "; ".join(str(p) for p in outcome.plan_problems[:5]))

st.subheader("KPIs of the learned plan")
st.caption("The small figures compare with the copilot alone.")
cards = kpi_cards(outcome.plan.kpis, outcome.copilot_plan.kpis)
for row in (cards[:5], cards[5:]):
    for col, card in zip(st.columns(5), row):
        col.metric(card.label, card.value, card.delta, delta_color=card.delta_color, border=True)

plans = {LEARNED: outcome.plan, COPILOT: outcome.copilot_plan}
if outcome.exact.plan is not None:
    plans[OPTIMUM] = outcome.exact.plan
tabs = st.tabs([name.capitalize() for name in plans])
for tab, (name, plan) in zip(tabs, plans.items()):
    with tab:
        st.plotly_chart(plots.gantt_figure(plan, outcome.product, name.capitalize()), key=f"gantt-{name}")

st.subheader("Compared")
kpis = outcome.kpis_by_plan()
c1, c2 = st.columns([2, 3])
c1.dataframe(kpi_table(kpis), hide_index=True, key="kpi_table")
c2.plotly_chart(plots.kpi_comparison_figure(kpis), key="kpi_compare")
st.caption(f"Exact optimum: {md(outcome.exact.message)}.")

curves = plots.plan_reward_curves(outcome.plan)
if curves is not None:
    st.plotly_chart(curves, key="reward_curves")

st.subheader("Downloads")
stem = f"{outcome.product.name}-plan"
d1, d2, d3, d4 = st.columns(4)
d1.download_button("Plan (CSV)", outcome.plan.to_csv(outcome.product), f"{stem}.csv", "text/csv",
                   key="dl_csv", on_click="ignore")
d2.download_button("Plan (JSON)", outcome.plan.to_json(), f"{stem}.json", "application/json",
                   key="dl_json", on_click="ignore")
d3.download_button("Report (HTML)", lambda: html_report(outcome.plan, outcome.product, kpis,
                                                        [f"Exact optimum: {outcome.exact.message}."]),
                   f"{stem}-report.html", "text/html", key="dl_report", on_click="ignore",
                   help="Settings, charts and KPIs in one file that opens offline.")
d4.download_button("Trained agents", outcome.agents, f"{outcome.product.name}-agents.pt",
                   "application/octet-stream", key="dl_agents", on_click="ignore",
                   help="Both DQN agents (torch); they load only with the same product.")
