"""Plan page: importances and settings in, one button trains, the plan and its comparisons out."""
import streamlit as st

import page_session
from hrc_gate import require_password

from hrc_core.dashboard import plots
from hrc_core.dashboard.app_state import (CARDS_PER_ROW, CYCLE_WEIGHT_HELP, DISTURBANCE_CHOICES, DISTURBANCES_HELP,
                                          disturbance_line,
                                          OBJECTIVE_HELP, SETTING_HELP,
                                          SETTING_LABELS, TIME_FACTORS_LINE, AppState, card_rows, duration_example,
                                          kpi_cards, kpi_table,
                                          result_notes, result_staleness, settings_from_inputs, training_caption,
                                          weights_from_inputs)
from hrc_core.errors import InputError
from hrc_core.dashboard.job_registry import JobLimitReached, registry
from hrc_core.dashboard.jobs import METHOD_LABELS, LiveCurve, TrainingJob, plan_with_agents
from hrc_core.dashboard.kpi_info import count
from hrc_core.dashboard.markdown import md
from hrc_core.dashboard.report import html_report
from hrc_core.settings import OBJECTIVES, OUTCOME_MODELS, SKILLS
from hrc_core.store import open_store
from hrc_core.training import EXPLORATIONS

st.set_page_config(page_title="Plan · HRC planner", layout="wide")
require_password()
state: AppState = page_session.state()
product = state.product.product

st.title("Plan")
st.caption(f"Product: **{md(product.name)}**, {product.n} components ({md(state.product.source)}).")
if state.product.draft_problems:
    st.warning(f"The product table has {count(len(state.product.draft_problems), 'problems')}; "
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
        L, H = SETTING_LABELS, SETTING_HELP
        c1.selectbox(L["skill"], SKILLS, key="skill", help=H["skill"])
        c1.number_input(L["episodes"], 1, 100_000, step=50, key="episodes", help=H["episodes"])
        c1.selectbox(L["exploration"], EXPLORATIONS, key="exploration", help=H["exploration"])
        c1.number_input(L["epsilon"], 0.0, 1.0, step=0.05, key="epsilon", help=H["epsilon"])
        c1.number_input(L["epsilon_decay"], 0.5, 1.0, step=0.005, format="%.3f", key="epsilon_decay",
                        help=H["epsilon_decay"])
        c2.selectbox(L["outcome_model"], OUTCOME_MODELS, key="outcome_model", help=H["outcome_model"])
        c2.checkbox(L["variable_times"], key="variable_times", help=H["variable_times"])
        c2.checkbox(L["failures"], key="failures", help=H["failures"])
        c2.number_input(L["seed"], 0, 2**31 - 1, step=1, key="seed", help=H["seed"])
        c1.selectbox("Objective", OBJECTIVES, key="objective", help=OBJECTIVE_HELP)
        c1.checkbox("Set the cycle weight myself", key="own_cycle_weight", help=CYCLE_WEIGHT_HELP)
        c1.number_input("Cycle weight (cost of one unit of cycle time)", 0.0, 10_000.0, step=0.5,
                        key="cycle_weight", help=CYCLE_WEIGHT_HELP,
                        disabled=not st.session_state["own_cycle_weight"] or st.session_state["objective"] != "cycle")
        c1.caption("Cycle weight: how much one unit of cycle time costs against one unit of quality.")
        c2.selectbox("Disturbances of a real cell", list(DISTURBANCE_CHOICES), key="disturbances",
                     format_func=DISTURBANCE_CHOICES.get, help=DISTURBANCES_HELP)
        if st.session_state["disturbances"] == "custom":
            unit = "s" if product.has_nominal_times else "time units"
            c2.number_input("The person takes another task than the screen says (% of their choices)", 0.0,
                            100.0, step=5.0, key="deviation_pct")
            c2.number_input(f"The cobot stops on average every ({unit} of its work, 0: never)", 0.0, 1e9,
                            step=60.0 if product.has_nominal_times else 5.0, key="cobot_mtbf")
            c2.number_input(f"A stop lasts on average ({unit})", 0.0, 1e9,
                            step=10.0 if product.has_nominal_times else 1.0, key="cobot_mttr")
            c2.number_input("A component turns out harder than the table says (% of components)", 0.0, 100.0,
                            step=5.0, key="condition_pct")
        c2.number_input("Exact planner: time limit (s)", 0.0, 120.0, step=5.0, key="exact_seconds",
                        help="How long the exact planner may search for the best plan before training starts "
                             "(under variable times or failures its plan is played and mended as the cell "
                             "goes); the agents then start from its plan. 0 skips it.")
    with st.expander("How a task's time is worked out"):
        st.caption(TIME_FACTORS_LINE)
        example = duration_example(product, st.session_state["skill"])
        if example:
            st.caption(example)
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
    if job.result is not None:
        state.result = job.result
    state.last_error = job.error
    state.job = None
    registry().release(page_session.key())
running = state.job is not None
page_session.save()  # the inputs and the latest result survive a reload
if state.last_error:
    st.error(f"The last run failed: {md(state.last_error)}")

st.caption("The plan handed over is the best the product knows for these settings: the exact planner's "
           "plan (proven optimal where it is in reach), the trained agents' and the fuzzy copilot's are each "
           "scored, and the best is kept. The exact plan shows within seconds; training then refines it.")

if st.button("Train and plan", type="primary", disabled=running or weights_error is not None, key="train"):
    try:
        cell_settings, training_settings = settings_from_inputs(state.inputs, product)
    except ValueError as exc:
        st.error(f"The settings cannot be used: {md(exc)}")
    else:
        store, store_error = None, None
        try:
            store = open_store()
        except Exception as exc:  # noqa: BLE001 - the run goes on without history
            store_error = f"the history database could not be opened, so this run is not kept: {exc}"
        state.last_error = None
        job = TrainingJob(product, state.product.data, cell_settings, training_settings, store=store,
                          exact_seconds=float(state.inputs["exact_seconds"]), store_error=store_error)
        try:
            state.job = registry().start(page_session.key(), job, page_session.session_id(),
                                         page_session.is_alive)
        except JobLimitReached as exc:
            st.error(f"Training cannot start now: {exc}.")
        else:
            st.rerun()  # redraw with the button disabled and the progress panel

with st.expander("Or plan with saved agents, without training"):
    agents_file = st.file_uploader("Saved agents (the Trained agents download, .pt)", type=["pt"], key="agents_upload",
                                   help="Agents trained on this same product: they plan with the settings above, "
                                        "nothing is trained. Agents of another product are refused.")
    if st.button("Plan with these agents", key="plan_agents", disabled=agents_file is None or running
                 or weights_error is not None):
        try:
            cell_settings, _ = settings_from_inputs(state.inputs, product)
        except ValueError as exc:
            st.error(f"The settings cannot be used: {exc}")
        else:
            try:
                store = open_store()
            except Exception as exc:  # noqa: BLE001 - the plan goes on without history
                store = None
                st.warning(f"The history database could not be opened, so this plan is not kept: {exc}")
            try:
                # one core of the server's limit while it plans (the exact solve runs in this thread)
                with registry().hold(f"{page_session.key()}:agents"), st.spinner("Planning with the saved agents..."):
                    state.result = plan_with_agents(product, state.product.data, agents_file.getvalue(),
                                                    cell_settings, float(state.inputs["exact_seconds"]), store,
                                                    f"the file {agents_file.name}")
                state.last_error = None
                page_session.save()
            except JobLimitReached as exc:
                st.error(f"Planning cannot start now: {exc}.")
            except InputError as exc:
                st.error(f"These agents cannot plan {md(product.name)}: {md(exc.report(5))}")
            except Exception as exc:  # noqa: BLE001 - a file the checks let through: a message, never a traceback
                import logging
                logging.getLogger(__name__).exception("planning with saved agents failed")
                st.error(f"These agents cannot plan {md(product.name)}: the file could not be used "
                         f"({type(exc).__name__}).")

# What the page redraws during training, and how often (benchmarks/app_latency.py measures what watching
# costs): two fragments, the progress line and the stop button every PROGRESS_SECONDS, the reward curve every
# CURVE_SECONDS, rebuilt only when episodes were played since (LiveCurve) and not drawn before the first one.
# Training runs in a process of its own (hrc_core.dashboard.jobs), so these redraws do not take its turn on
# the server's interpreter lock.
PROGRESS_SECONDS = 0.4
CURVE_SECONDS = 2.0


def progress_panel():
    job = state.job
    if job is None:
        return
    snap = job.snapshot(rewards=False)
    st.progress(snap.fraction, text=snap.text())
    if job.preliminary is not None and st.session_state.get("shown_preliminary") != id(job):
        st.session_state["shown_preliminary"] = id(job)
        st.rerun()                       # the exact plan is known: show it while the agents train
    if st.button("Stop training", disabled=snap.stop_requested or snap.phase != "training", key="stop"):
        job.stop()
    if job.finished:
        st.rerun()


def curve_panel():
    job = state.job
    if job is None:
        return
    curve = st.session_state.setdefault("live_curve_cache", LiveCurve())
    figure = curve.figure(job)
    if figure is None:
        st.caption("The reward curve appears here once the first episodes are played.")
    else:
        st.plotly_chart(figure, key="live_curve")


if running:
    st.fragment(run_every=PROGRESS_SECONDS)(progress_panel)()
    st.fragment(run_every=CURVE_SECONDS)(curve_panel)()

# ---------------------------------------------------------------- the result
result = state.result
if running and state.job.preliminary is not None:
    result = state.job.preliminary           # the best plan known before training, while the agents train
if result is None:
    if not running:
        st.info("Set the importances, then press **Train and plan**.")
    st.stop()

st.divider()
st.header(f"Result for {md(result.product.name)}")
stale = result_staleness(result, product, state.inputs)
if stale:
    st.warning(stale)
label = METHOD_LABELS.get(result.method, result.method)
st.success(f"**The plan: the {label}** — {md(result.headline or label)}.")
under = disturbance_line(result.plan, "s" if product.has_nominal_times else "")
if under:
    st.caption(under)
spent = {m: c.get("seconds") for m, c in (result.plan.extra.get("candidates") or {}).items() if c.get("kpis")}
if spent:
    words = {"exact": "the exact solve", "copilot": "the copilot", "learned": "training"}
    st.caption("Where the time went: " + ", ".join(f"{words.get(m, m)} {float(v):.1f} s" for m, v in spent.items())
               + ".")
if result.preliminary:
    st.info("The agents are training (progress above). This is the best plan known so far; it is replaced "
            "only if the trained agents earn more.")
equals_optimum = (result.exact.status.lower() == "optimal" and result.exact.plan is not None
                  and result.learned_plan is not None
                  and abs(result.exact.plan.kpis.get("episode_reward", 0)
                          - result.learned_plan.kpis.get("episode_reward", 0)) < 1e-6)
if result.agents_source:
    st.caption(f"{md(result.product.name)}: planned with the saved agents of {md(result.agents_source)} (trained "
               f"for {result.training_settings.episodes} episodes when they were saved), no training here"
               + (f"; kept in the history as run #{result.run_id}." if result.run_id is not None else "."))
elif not result.preliminary:
    st.caption(training_caption(md(result.product.name), result.plan.training, result.stopped, result.run_id,
                                equals_optimum))
if result.store_error:
    st.warning(md(result.store_error))
if result.plan_problems:
    st.warning("The plan did not pass validation: " + "; ".join(str(p) for p in result.plan_problems[:5]))
for note in result_notes(result.plan):
    st.info(note)

seconds = result.product.has_nominal_times
st.subheader("KPIs so far (the agents are training)" if result.preliminary else "KPIs of the plan")
st.caption("The small figures compare with the copilot alone. The makespan is when the last task ends; the "
           "total time adds up both operators' work, so it is larger when they work at the same time. "
           + ("Times are in seconds (the product gives task times)." if seconds else
              "Times are in the model's time units (the product gives no task times)."))
for row in card_rows(kpi_cards(result.plan.kpis, result.copilot_plan.kpis, seconds=seconds)):
    for col, card in zip(st.columns(CARDS_PER_ROW), row):
        col.metric(card.label, card.value, card.delta, delta_color=card.delta_color, border=True, help=card.help)

plans = {label: result.plan}
for name, other in ((METHOD_LABELS["exact"], result.exact.plan), (METHOD_LABELS["learned"], result.learned_plan),
                    (METHOD_LABELS["copilot"], result.copilot_plan)):
    if other is not None and name != label:
        plans[name] = other
tabs = st.tabs([name.capitalize() + (" (the plan)" if name == label else "") for name in plans])
for tab, (name, plan) in zip(tabs, plans.items()):
    with tab:
        st.plotly_chart(plots.gantt_figure(plan, result.product, name.capitalize()), key=f"gantt-{name}")
        st.caption("Each bar is one task, named by the component's id; hover a bar for its name. Below, each "
                   "operator's tasks in order" + (" (times in seconds)." if seconds else " (times in time units)."))
        for col, (who, rows) in zip(st.columns(2), plots.sequence_rows(plan, result.product).items()):
            col.markdown(f"**{who}**: {count(len(rows), 'tasks')}")
            if rows:
                col.dataframe(rows, hide_index=True, key=f"sequence-{name}-{who}")

st.subheader("Compared")
kpis = result.kpis_by_plan()
st.dataframe(kpi_table(kpis, seconds), hide_index=True, key="kpi_table")
st.plotly_chart(plots.kpi_comparison_figure(kpis), key="kpi_compare")
st.caption(f"Exact plan: {md(result.exact.message)}.")

curves = plots.plan_reward_curves(result.plan)
if curves is not None:
    st.plotly_chart(curves, key="reward_curves")

st.subheader("Downloads")
name = result.product.name
st.caption(f"Every file below is the result for **{md(name)}** ({result.product.n} components, product "
           f"sha256 {result.plan.product.get('sha256', '')[:12]}…), the {label}" +
           (", not the current product." if stale and "not for the current" in stale else "."))
stem = f"{name}-plan"
d1, d2, d3, d4 = st.columns(4)
d1.download_button(f"Plan (CSV) · {md(name)}", result.plan.to_csv(result.product), f"{stem}.csv", "text/csv",
                   key="dl_csv", on_click="ignore")
d2.download_button(f"Plan (JSON) · {md(name)}", result.plan.to_json(), f"{stem}.json", "application/json",
                   key="dl_json", on_click="ignore")
d3.download_button(f"Report (HTML) · {md(name)}", lambda: html_report(result.plan, result.product, kpis,
                                                                  [f"The plan: the {label}, {result.headline}.",
                                                                   f"Exact plan: {result.exact.message}."]),
                   f"{stem}-report.html", "text/html", key="dl_report", on_click="ignore",
                   help="Settings, charts and KPIs in one file that opens offline.")
if result.agents:
    d4.download_button(f"Trained agents · {md(name)}", result.agents, f"{name}-agents.pt",
                       "application/octet-stream", key="dl_agents", on_click="ignore",
                       help="Both DQN agents (torch); they load only with the same product.")
else:
    d4.caption("The trained agents can be downloaded once training ends.")
