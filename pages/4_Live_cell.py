"""Live cell page: repair, rolling re-optimisation, the trained agents or the copilot alone dispatch a
running cell, report by report. The method's default is ``recommend.live_method``'s, with its reason.

The session lives in the store (``live_sessions``) and is written after every
report and override; the URL carries its key (``?live=<random token>``), so a
reload or a server restart resumes it with ``Dispatcher.resume``, and nobody
reaches it by guessing. The list of open sessions shows only those this
browser session started or opened. Data (names, ids, messages) is shown
through ``md`` so that it is never rendered as Markdown.
"""
import pandas as pd
import streamlit as st

import page_session
from hrc_gate import require_password

from hrc_core.dashboard import live, plots
from hrc_core.dashboard.app_state import CARDS_PER_ROW, AppState, card_rows, kpi_cards, settings_from_inputs
from hrc_core.dashboard.job_registry import JobLimitReached, registry
from hrc_core.dispatch import REPAIR_TIME_LIMIT, DispatchError
from hrc_core.errors import InputError
from hrc_core.dashboard.markdown import md
from hrc_core.dashboard.plots import DECIDER_LABELS, OPERATOR_ROWS
from hrc_core.dashboard.recommend import live_method, recommendation
from hrc_core.settings import CellSettings
from hrc_core.store import open_store

st.set_page_config(page_title="Live cell · HRC planner", layout="wide")
require_password()
state: AppState = page_session.state()

LIVE = "hrc_live"  # this browser session's hrc_core.dashboard.live.LiveSession (kept beside the AppState)
MESSAGE = "hrc_live_message"
KNOWN = "hrc_live_keys"  # the keys of the sessions this browser session started or opened
CLOCK_SECONDS = 1.0  # how often the clock redraws (and checks whether another window reported)
COPILOT_SOURCE = "The copilot alone, on the current product"
RUN_SOURCE = "The plan of a stored run (as that run handed it over)"
FILE_SOURCE = "Saved agents (a file), on the current product"
REPAIR_SOURCE = "Repair: the optimal plan, repaired as the cell goes, on the current product"
ROLLING_SOURCE = "Rolling re-optimisation, on the current product"
SOURCES = [REPAIR_SOURCE, ROLLING_SOURCE, COPILOT_SOURCE, RUN_SOURCE, FILE_SOURCE]
MODES = {REPAIR_SOURCE: "repair", ROLLING_SOURCE: "rolling", COPILOT_SOURCE: None}

st.title("Live cell")
try:
    store = open_store()
except Exception as exc:  # noqa: BLE001 - a database problem is a message, not a traceback
    st.error(f"The database could not be opened, so no live session can be kept: {md(exc)}")
    st.stop()


def say(kind: str, text: str) -> None:
    st.session_state[MESSAGE] = (kind, text)


def remember(s: live.LiveSession) -> None:
    st.session_state[LIVE] = s
    st.session_state.setdefault(KNOWN, set()).add(s.id)
    st.query_params["live"] = s.id


def forget() -> None:
    st.session_state.pop(LIVE, None)
    if "live" in st.query_params:
        del st.query_params["live"]


# ---------------------------------------------------------------- which session
session: live.LiveSession | None = st.session_state.get(LIVE)
wanted = st.query_params.get("live")
if session is None and wanted:
    try:
        session = live.load_live(store, wanted)
    except live.LiveError as exc:
        say("warning", f"{md(exc)}.")
        forget()
    else:
        remember(session)
        if session.is_open:
            say("info", f"Live session {md(session.name)} resumed where it was ({len(session.state()['log'])} "
                        f"attempt(s) recorded).")
elif session is not None:
    try:
        session.refresh(store)
    except live.LiveError as exc:
        say("warning", f"{md(exc)}.")
        forget()
        session = None
    except Exception as exc:  # noqa: BLE001 - shown from memory; the next action checks again
        say("warning", f"The database could not be read; showing this session as last seen: {md(exc)}")
    if session is not None and st.query_params.get("live") != session.id:
        st.query_params["live"] = session.id

if MESSAGE in st.session_state:
    kind, text = st.session_state.pop(MESSAGE)
    getattr(st, kind)(text)


# ---------------------------------------------------------------- starting or resuming
def start_panel():
    st.markdown("The cell on the floor does the work; this page says who takes which task next, and you "
                "report each task as **done** or **failed** when it ends. Every report is stored at once, so a "
                "reload or a server restart carries on where it was.")
    runs, runs_error = [], None
    try:
        runs = store.list_runs()
    except Exception as exc:  # noqa: BLE001
        runs_error = exc
    p = state.product.product
    try:
        cell_settings, _ = settings_from_inputs(state.inputs, p)
    except (ValueError, TypeError, KeyError) as exc:     # the Plan page's inputs; they are kept as they are
        st.error(f"The Plan page's settings are not valid, so no session on the current product can start: "
                 f"{md(exc)}")
        cell_settings = None
    # on the floor times vary and the cobot may fail: the advice is the one for an uncertain cell
    advice = live_method(p.name, p.n, (cell_settings or CellSettings()).replace(variable_times=True, failures=True),
                         agents=bool(runs))
    default = {"repair": REPAIR_SOURCE, "rolling": ROLLING_SOURCE, "agents": RUN_SOURCE}.get(advice.method,
                                                                                            COPILOT_SOURCE)
    source = st.radio("Who dispatches", SOURCES, index=SOURCES.index(default), key="live_source")
    st.caption(md(advice.line))
    agents_file = None
    if source == RUN_SOURCE:
        if runs_error is not None:
            st.error(f"The history could not be read: {md(runs_error)}")
        if not runs:
            st.info("No trained runs yet: train one on the Plan page, or dispatch with the copilot alone.")
        else:
            labels = {r.id: r.label() for r in runs}
            st.selectbox("Run", list(labels), format_func=labels.get, key="live_run")
    elif source == FILE_SOURCE:
        agents_file = st.file_uploader("Saved agents (the Trained agents download, .pt)", type=["pt"],
                                       key="live_agents_upload",
                                       help=f"Agents trained on the current product ({md(p.name)}); agents of another "
                                            "product are refused.")
    else:
        st.caption(f"Product: **{md(p.name)}**, {p.n} components ({md(state.product.source)}); the skill level and "
                   "importances are those of the Plan page."
                   + (f" The optimal plan is solved at the start (at most {REPAIR_TIME_LIMIT:g} s)."
                      if source == REPAIR_SOURCE else ""))
    if st.button("Start", type="primary", key="live_start", disabled=(source == RUN_SOURCE and not runs)
                 or (source == FILE_SOURCE and agents_file is None) or (source in MODES and cell_settings is None)):
        try:
            if source == RUN_SOURCE:
                new = live.start_from_run(store, int(st.session_state["live_run"]))
            elif source == FILE_SOURCE:
                if not agents_file.getvalue():        # b"" would mean "no agents" below: refused here
                    raise live.LiveError("the saved-agents file is empty: not a saved-agents file")
                new = live.start_live(store, state.product.product, state.product.data,
                                      agents_bytes=agents_file.getvalue())
            else:
                # the exact solve runs in this thread: one core of the server's limit of heavy work while it does
                with registry().hold(f"{page_session.key()}:live"), \
                        st.spinner("Solving the optimal plan…" if source == REPAIR_SOURCE else "Starting…"):
                    new = live.start_live(store, p, state.product.data, settings=cell_settings,
                                          mode=MODES[source])
        except JobLimitReached as exc:
            st.error(f"The live session cannot start now: {exc}.")
        except (live.LiveError, InputError, ValueError) as exc:
            st.error(f"The live session could not start: {md(exc)}")
        else:
            remember(new)
            st.rerun()

    try:
        open_sessions = store.list_live(keys=sorted(st.session_state.get(KNOWN, ())))
    except Exception as exc:  # noqa: BLE001
        st.error(f"The open live sessions could not be listed: {md(exc)}")
        return
    if open_sessions:
        st.subheader("Open live sessions")
        st.caption("The sessions this browser started or opened; any other opens from its own link.")
        labels = {s.id: s.label() for s in open_sessions}
        pick = st.selectbox("Resume an open session", list(labels), format_func=labels.get, key="live_pick")
        if st.button("Resume", key="live_resume"):
            try:
                resumed = live.load_live(store, pick)
            except live.LiveError as exc:
                st.error(f"{md(exc)}.")
            else:
                remember(resumed)
                st.rerun()


if session is None:
    start_panel()
    st.stop()


# ---------------------------------------------------------------- the running session
def report(operator: str, task: str, outcome: str) -> None:
    s = st.session_state.get(LIVE)
    if s is None:
        return
    try:
        s.report(open_store(), operator, task, outcome)
    except DispatchError as exc:
        say("error", f"That cannot be recorded: {md(exc)}.")
    except live.LiveError as exc:
        say("warning", f"{md(exc)}.")


def undo() -> None:
    s = st.session_state.get(LIVE)
    if s is None:
        return
    try:
        last = s.undo(open_store())
    except DispatchError as exc:
        say("error", f"Nothing was undone: {md(exc)}.")
    except live.LiveError as exc:
        say("warning", f"{md(exc)}.")
    else:
        say("success", "Undone: " + describe_event(last) + ".")


def cobot_stop(restart: bool) -> None:
    s = st.session_state.get(LIVE)
    if s is None:
        return
    try:
        (s.restart if restart else s.stop)(open_store())
    except DispatchError as exc:
        say("error", f"That cannot be recorded: {md(exc)}.")
    except live.LiveError as exc:
        say("warning", f"{md(exc)}.")


def describe_event(e: dict) -> str:
    if e.get("event") in ("stop", "restart"):
        what = "stop" if e["event"] == "stop" else "restart"
        return f"the cobot's {what} at {float(e.get('time') or 0):g} s"
    who = OPERATOR_ROWS.get(e.get("operator"), "?").lower()
    if e.get("event") == "report":
        return (f"the {who}'s report '{md(e.get('outcome'))}' of task {md(e.get('task'))} at "
                f"{float(e.get('time') or 0):g} s")
    return f"the override giving task {md(e.get('task'))} to the {who} at {float(e.get('time') or 0):g} s"


def override(operator: str) -> None:
    s = st.session_state.get(LIVE)
    task = st.session_state.get(f"live_override_task_{operator}")
    if s is None:
        return
    if task is None:
        say("error", f"Choose a task for the {OPERATOR_ROWS[operator].lower()} first.")
        return
    try:
        s.override(open_store(), operator, str(task))
    except DispatchError as exc:
        say("error", f"That override cannot be made: {md(exc)}.")
    except live.LiveError as exc:
        say("warning", f"{md(exc)}.")


d = session.dispatcher
product = session.product
st.caption(f"Live session {md(session.name)}: **{md(product.name)}**, {product.n} components, dispatched by "
           f"{session.source}. The link of this page resumes it: keep it to yourself, whoever has it can "
           "report into this cell.")
# on the floor times vary and the cobot may fail: the advice is the one for an uncertain cell
advice = recommendation(product.name, product.n, d.cell.settings.replace(variable_times=True, failures=True))
if advice:
    st.info(md(advice))
if (note := live.repair_note(d)) is not None:
    getattr(st, note[0])(md(note[1]))


def clock():
    s = st.session_state.get(LIVE)
    if s is None:
        return
    if s.finished or not s.is_open:
        st.metric("Clock", f"{s.dispatcher.ep.time:,.1f} s", help="The time of the last report.", border=True)
        return
    st.metric("Clock", f"{s.elapsed():,.0f} s", border=True,
              help="Seconds since the start of this live session; reports and overrides are recorded at this time.")
    try:
        changed = store.live_version(s.id) != s.version
    except Exception:  # noqa: BLE001 - checked again at the next tick
        changed = False
    if changed:                          # another window reported: redraw the whole page
        st.rerun()


top = st.columns([1, 1, 1, 2])
with top[0]:
    if session.is_open and not session.finished:
        st.fragment(run_every=CLOCK_SECONDS)(clock)()
    else:
        clock()
snap = session.state()
top[1].metric("Done", f"{len(snap['done'])} of {product.n}", border=True)
top[2].metric("Attempts", f"{len(snap['log'])}", border=True)

if not session.is_open and not session.finished:
    st.warning(f"Live session {md(session.name)} was closed unfinished; it can be exported but not continued.")


def operator_panel(operator: str):
    row = OPERATOR_ROWS[operator]
    st.subheader(row)
    info = live.task_details(d, operator)
    running = session.is_open and not session.finished
    if operator == "cobot" and running:
        if d.ep.down:
            st.warning("The cobot is stopped: it gets no task until it works again.")
            st.button("The cobot works again", key="live_cobot_restart", on_click=cobot_stop, args=(True,),
                      width="stretch")
        else:
            st.button("The cobot stopped", key="live_cobot_stop", on_click=cobot_stop, args=(False,),
                      help="A protective stop or a fault: the task it was doing, if any, starts over later "
                           "(its work so far is lost) and the person may be given it.", width="stretch")
    if info is None:
        if session.finished:
            st.success("Finished.")
        elif running:
            st.info(live.waiting_reason(d, operator))
        else:
            st.info("No task: the session is closed.")
    else:
        who = DECIDER_LABELS.get(info["decided_by"], info["decided_by"])
        name = f" · {md(info['name'])}" if info["name"] else ""
        st.markdown(f"#### Task {md(info['task'])}{name}")
        st.markdown(
            f"- since **{info['started']:g} s**, chosen by {md(who) if who.startswith('a ') else 'the ' + md(who)}\n"
            f"- difficulty **{info['difficulty']:g}** ({info['difficulty_class']})\n"
            f"- {row.lower()}'s feasibility **{info['feasibility']:g}** ({info['feasibility_class']})\n"
            f"- hazardous: **{'yes' if info['hazardous'] else 'no'}** · ergonomic risk: "
            f"**{info['ergonomic_risk']}** · tool: **{md(info['tool'])}**")
        if not info["can_complete"]:
            st.warning(f"By the product table the {row.lower()} cannot complete this task (Low feasibility or "
                       "High difficulty): expect *failed*.")
        b1, b2 = st.columns(2)
        b1.button("Done", key=f"live_done_{operator}", type="primary", disabled=not running, on_click=report,
                  args=(operator, info["task"], "done"), width="stretch")
        b2.button("Failed", key=f"live_failed_{operator}", disabled=not running, on_click=report,
                  args=(operator, info["task"], "failed"), width="stretch")
    reasons = pd.DataFrame(live.reasons_rows(d, operator))
    if len(reasons):
        if (d.repair is not None or d.rolling is not None) and info is not None and info["decided_by"] == "optimal":
            st.caption("Why: the plan's list for this operator: this task, then its next planned ones (beside "
                       "them, how well each suits this operator by the fuzzy copilot's rules, 0 to 1).")
        elif d.agents is not None and info is not None and info["decided_by"] == "rl":
            st.caption("Why: the learned agents' first choices for this operator, best first (beside them, how "
                       "well each suits this operator by the fuzzy copilot's rules, 0 to 1).")
        else:
            st.caption("Why: the tasks that suit this operator best by the fuzzy copilot's rules (0 to 1), "
                       "best first.")
        st.dataframe(reasons, hide_index=True, key=f"live_reasons_{operator}")
    if running:
        options = live.override_options(d, operator)
        # A key and state tracking keep the box open while a task is chosen in it (without them the
        # rerun that follows the choice closed it and hid the button).
        with st.expander(f"Override: give the {row.lower()} another task", key=f"live_override_box_{operator}",
                         on_change="rerun"):
            if not options:
                st.caption("No other task is open to it now.")
            else:
                names = {c.id: c.name for c in product.components}
                st.selectbox("Task", options, key=f"live_override_task_{operator}",
                             format_func=lambda t: f"{t} · {names.get(t, '')}" if names.get(t) else t)
                st.button(f"Give it to the {row.lower()}", key=f"live_override_{operator}", on_click=override,
                          args=(operator,))


left, right = st.columns(2)
with left:
    operator_panel("human")
with right:
    operator_panel("cobot")

if session.is_open and not session.finished and all(v is None for v in d.assignments().values()):
    st.warning("Nobody has a task now, though components remain: give one with an override.")

st.plotly_chart(plots.live_gantt(session), key="live_gantt")

if snap["log"]:
    with st.expander("What has happened (the log)"):
        st.dataframe(pd.DataFrame(live.log_rows(d)), hide_index=True, key="live_log")

plan = session.plan()
if session.finished:
    st.success(f"All {product.n} components are done, at {d.ep.time:g} s. The executed log is a plan "
               f"({plan.schema}): download it below.")
    for row in card_rows(kpi_cards(plan.kpis, seconds=True)):
        for col, card in zip(st.columns(CARDS_PER_ROW), row):
            col.metric(card.label, card.value, border=True)
if session.finished or not session.is_open:
    stem = f"live-{session.name}-{product.name}"
    d1, d2, d3 = st.columns([1, 1, 3])
    d1.download_button("Plan (JSON)", plan.to_json(), f"{stem}-plan.json", "application/json", key="live_json",
                       on_click="ignore")
    d2.download_button("Plan (CSV)", plan.to_csv(product), f"{stem}-plan.csv", "text/csv", key="live_csv",
                       on_click="ignore")

st.divider()
a1, a2 = st.columns(2)
if a1.button("Leave this session" if session.is_open and not session.finished else "Start another live session",
             key="live_leave", help="An unfinished session stays open in the database and can be resumed."):
    forget()
    st.rerun()
last = session.last_event()
if session.is_open and not session.finished and last is not None:
    a1.button("Undo the last report", key="live_undo", on_click=undo,
              help=f"Takes back {describe_event(last)}; the assignments go back to what they were before it.")
if session.is_open and not session.finished:
    with a2:
        sure = st.checkbox(f"Yes, close live session {md(session.name)} unfinished", key="live_confirm_close")
        if st.button("Close it", disabled=not sure, key="live_close"):
            session.close(store)
            st.session_state.pop("live_confirm_close", None)
            st.rerun()
