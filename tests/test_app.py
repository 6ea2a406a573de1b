"""Every page of the dashboard under Streamlit's AppTest, without a browser (the service modules
have their own tests: test_dashboard_app_state.py, test_dashboard_jobs.py)."""
from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from conftest import DATA, csv_bytes, mini_rows, set_cell, table_starting_with
from hrc_core.dashboard.app_state import AppState, ProductSlot, default_inputs, table_from_csv
from hrc_core.plan import validate_plan
from hrc_core.dashboard.jobs import TrainingJob
from hrc_core.product import MAX_BYTES, load_product
from hrc_core.settings import CellSettings
from hrc_core.training import TrainingSettings

APP = str(Path(__file__).resolve().parent.parent / "app.py")
METER = (DATA / "electric_meter.csv").read_bytes()
DISK = (DATA / "hard_disk_drive.csv").read_bytes()

pytestmark = pytest.mark.usefixtures("database")   # each test its own run history (conftest)


# ================================================================ the pages under AppTest
def _app() -> AppTest:
    return AppTest.from_file(APP, default_timeout=30)


def _state(at) -> AppState:
    return at.session_state["hrc"]


def _no_exception(at):
    assert len(at.exception) == 0, [e.value for e in at.exception]


_table = table_starting_with


def _plotly_specs(at) -> list[dict]:
    return [json.loads(e.proto.spec) for e in at.get("plotly_chart")]


def _train(at, episodes=5, timeout=60.0):
    at.number_input(key="episodes").set_value(episodes)
    at.button(key="train").click().run()
    _no_exception(at)
    deadline = time.time() + timeout
    while time.time() < deadline:
        if _state(at).job is None and _state(at).result is not None:
            break
        time.sleep(0.2)
        at.run()
    _no_exception(at)
    return at


def test_the_sidebar_lists_start_then_every_file_of_pages_in_order():
    import ast
    tree = ast.parse(Path(APP).read_text())
    names = {t.id: n.value for n in tree.body if isinstance(n, ast.Assign) for t in n.targets}
    pages = ast.literal_eval(names["PAGES"])
    assert list(pages) == sorted(p.name for p in (Path(APP).parent / "pages").glob("*.py"))
    assert ast.literal_eval(names["START_TITLE"]) == "Start"
    at = _app().run()                                  # the start page by default, through st.navigation
    _no_exception(at)
    assert at.title[0].value == "Human-robot collaborative disassembly planner"
    for name in pages:                                 # every listed page opens through it
        at.switch_page(f"pages/{name}").run()
        _no_exception(at)


def test_home_page():
    at = _app().run()
    _no_exception(at)
    assert "electric_meter" in at.info[0].value and "35 components" in at.info[0].value


def test_product_page_shows_the_sample_its_table_and_graph():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    _no_exception(at)
    assert "is valid: 35 components" in at.success[0].value
    assert len(at.data_editor) == 1 and at.data_editor[0].value.shape == (35, 19)   # the problems column first
    assert at.data_editor[0].value.columns[0] == "problems"
    graph = _plotly_specs(at)[0]
    assert sum(len(t.get("x", [])) for t in graph["data"][1:]) == 35
    at.radio(key="colour_by").set_value("difficulty").run()
    names = [t["name"] for t in _plotly_specs(at)[0]["data"][1:]]
    assert names == ["Low difficulty", "Medium difficulty", "High difficulty"]
    assert {b.label for b in at.download_button} == {"Download this table (CSV)", "Download the template (CSV)"}


def test_the_file_pickers_accept_csv_only_and_a_european_file_is_read_saying_so():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    assert list(at.file_uploader(key="upload").proto.type) == [".csv"]
    assert ProductSlot().upload(b"\x89PNG", "photo.png")[0].message.startswith("'photo.png' is not a .csv file")
    from test_product import european
    euro = european(DISK.replace(b"spindle motor", "spindle mot\u00f6r".encode()))
    at.file_uploader(key="upload").upload("euro.csv", euro, "text/csv").run()
    _no_exception(at)
    assert _state(at).product.product.n == 15
    assert _state(at).product.product.components[0].name == "spindle mot\u00f6r"
    assert any("euro.csv: Read as Windows-1252" in i.value and "semicolon-separated" in i.value for i in at.info)


@pytest.mark.parametrize("name, data, words", [
    ("broken.csv", csv_bytes(set_cell(mini_rows(), "3", "weight", "heavy")), ["3", "weight", "not a number"]),
    ("latin.csv", b"id,name\n1,Ger\x81t\n", ["not UTF-8"]),
    ("big.csv", b"id,name\n" + b"1,x\n" * (MAX_BYTES // 4 + 10), ["limit"]),
    ("binary.csv", b"\x89PNG\r\n\x1a\n\x00\x00", ["binary"]),
    ("short.csv", b"id,name,strength\n1,a\n", ["fields"]),
])
def test_product_page_refuses_bad_uploads_without_a_traceback(name, data, words):
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    before = _state(at).product.product
    at.file_uploader(key="upload").upload(name, data, "text/csv").run()
    _no_exception(at)
    assert "was refused" in at.error[0].value and "unchanged" in at.error[0].value
    table = _table(at, "row (id)")
    text = " ".join(table.astype(str).agg(" ".join, axis=1))
    for w in words:
        assert w in text, (w, text)
    assert _state(at).product.product is before
    assert "is valid: 35 components" in at.success[0].value
    at.file_uploader(key="upload").clear().run()                  # emptied: the message goes
    _no_exception(at)
    assert len(at.error) == 0 and _state(at).product.product is before


def test_product_page_takes_a_good_upload():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    at.file_uploader(key="upload").upload("disk.csv", DISK, "text/csv").run()
    _no_exception(at)
    assert len(at.error) == 0
    assert "**disk** is valid: 15 components" in at.success[0].value
    assert at.data_editor[0].value.shape == (15, 19)


def test_product_page_lists_edit_problems_by_row_and_column():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    key = f"editor-{_state(at).product.editor_version}"
    at.session_state[key] = {"edited_rows": {2: {"weight": "heavy"}, 5: {"ergonomic_risk": "huge"}},
                             "added_rows": [], "deleted_rows": []}
    at.run()
    _no_exception(at)
    assert "2 problems" in at.error[0].value
    table = _table(at, "row (id)")
    assert sorted(zip(table["row (id)"], table["column"])) == [("3", "weight"), ("6", "ergonomic_risk")]
    assert _state(at).product.product.n == 35 and _state(at).product.data == METER
    at.session_state[key] = {"edited_rows": {2: {"weight": "3"}}, "added_rows": [], "deleted_rows": []}
    at.run()
    _no_exception(at)
    assert len(at.error) == 0 and "edited" in at.success[0].value
    assert _state(at).product.product.components[2].weight == 3.0


def _edit(at, changes: dict):
    """Record edits in the Product page's grid, as the widget does, and rerun."""
    key = f"editor-{_state(at).product.editor_version}"
    at.session_state[key] = {"edited_rows": changes, "added_rows": [], "deleted_rows": []}
    return at.run()


def test_an_upload_asks_before_it_replaces_an_edited_table_and_undo_brings_the_edits_back():
    # the upload used to replace a valid edited draft at once, without a word and without a way back
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    _edit(at, {2: {"weight": "3"}})
    slot = _state(at).product
    edited = slot.draft_data
    assert slot.has_edits and slot.product.components[2].weight == 3.0
    at.file_uploader(key="upload").upload("disk.csv", DISK, "text/csv").run()
    _no_exception(at)
    assert slot.product.n == 35 and slot.draft_data == edited             # nothing replaced yet
    assert any("disk.csv" in w.value and "Replace your edits" in w.value for w in at.warning)
    at.button(key="keep_draft").click().run()
    assert slot.product.n == 35 and slot.draft_data == edited and slot.pending_upload is None
    assert not [w for w in at.warning if "Replace your edits" in w.value]
    at.file_uploader(key="upload").upload("disk2.csv", DISK, "text/csv").run()
    at.button(key="confirm_upload").click().run()
    _no_exception(at)
    assert slot.product.n == 15 and "**disk2** is valid" in at.success[0].value
    assert at.button(key="undo").label == "Undo uploading disk2.csv"
    at.button(key="undo").click().run()
    _no_exception(at)
    assert slot.product.n == 35 and slot.draft_data == edited and slot.product.components[2].weight == 3.0
    assert at.data_editor[0].value["weight"].iloc[2] == "3"              # the grid shows the edit again
    at.button(key="undo").click().run()                                  # and the edit itself is undone
    assert slot.data == METER and not slot.has_edits
    assert at.data_editor[0].value["weight"].iloc[2] == "2"


def test_an_upload_over_an_unedited_table_needs_no_question():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    at.file_uploader(key="upload").upload("disk.csv", DISK, "text/csv").run()
    assert _state(at).product.product.n == 15 and len(at.warning) == 0


def test_while_the_table_is_invalid_the_graph_is_not_shown_as_if_it_were_the_tables():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    assert len(at.expander) == 1                                          # the column guide only
    _edit(at, {2: {"weight": "heavy"}})
    _no_exception(at)
    assert any("has no graph yet" in w.value and "last valid version (electric_meter, 35 components)" in w.value
               for w in at.warning)
    box = next(e for e in at.expander if e.label == "The last valid version's graph")
    assert len(box.get("plotly_chart")) == 1
    _edit(at, {2: {"weight": "3"}})
    assert not [w for w in at.warning if "no graph" in w.value]
    assert not [e for e in at.expander if e.label == "The last valid version's graph"]


def test_the_column_guide_gives_every_column_a_scale_and_an_example():
    from hrc_core.dashboard.app_state import COLUMN_GUIDE, COLUMN_HELP
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    guide = _table(at, "column")
    assert list(guide.columns) == ["column", "what it is", "scale", "example"] and len(guide) == len(COLUMN_GUIDE)
    assert set(table_from_csv((DATA / "template.csv").read_bytes()).columns) <= set(guide["column"])
    for c, text in COLUMN_HELP.items():                   # it said "Feature §4.4.3, number >= 0."
        assert "Scale:" in text and "Example:" in text and "§" not in text, c
    assert "times the factor of the task's difficulty and the person's skill" in COLUMN_HELP["human_time"]
    captions = " ".join(c.value for c in at.caption)
    assert "Difficulty = strength + weight" in captions and "factor × the nominal time, in seconds" in captions


def test_product_page_opens_another_case_study():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    at.selectbox(key="case_study").select_index(1)
    at.button(key="open_case").click().run()
    _no_exception(at)
    assert "hard_disk_drive** is valid: 15 components" in at.success[0].value


def test_plan_page_donut_follows_the_importances():
    at = _app().run()
    at.switch_page("pages/2_Plan.py").run()
    _no_exception(at)
    donut = _plotly_specs(at)[0]["data"][0]
    assert donut["type"] == "pie" and donut["values"] == [50, 50, 50]
    at.slider(key="economic").set_value(80).run()
    at.slider(key="social").set_value(10).run()
    assert _plotly_specs(at)[0]["data"][0]["values"] == [80, 10, 50]
    for k in ("economic", "social", "environmental"):
        at.slider(key=k).set_value(0)
    at.run()
    _no_exception(at)
    assert "cannot all be 0" in at.error[0].value
    assert at.button(key="train").disabled


def test_plan_page_settings_are_in_plain_words_with_the_documented_defaults():
    at = _app().run()
    at.switch_page("pages/2_Plan.py").run()
    assert "practice runs" in at.number_input(key="episodes").help
    assert at.number_input(key="episodes").value == 300 and at.selectbox(key="skill").value == "medium"
    assert at.checkbox(key="failures").value is False and at.selectbox(key="exploration").value == "fuzzy"
    widgets = [*at.number_input, *at.selectbox, *at.checkbox, *at.slider]
    for w in widgets:                       # the page said "ε decay per episode", "§4.4.2", "`T_var`", "FIS"
        for jargon in ("ε", "§", "`", "FIS", "T_var", "Table 7"):
            assert jargon not in w.label + (w.help or ""), (w.label, jargon)
    assert at.number_input(key="epsilon_decay").label == "Exploration kept after each episode"
    # how the table's times come from difficulty and skill, with an example on the product: the template
    # gives task times, so the example multiplies a nominal time
    captions = " ".join(c.value for c in at.caption)
    assert "factor × the nominal time" in captions
    assert "Example: the person (skill medium) takes 3 time units" in captions
    at.switch_page("pages/1_Product.py").run()
    at.selectbox(key="case_study").set_value("Template: battery pack (5 components)")
    at.button(key="open_case").click().run()
    at.switch_page("pages/2_Plan.py").run()
    assert "takes 2 × 30 s = 60 s for 1 housing shell" in " ".join(c.value for c in at.caption)


def test_plan_page_trains_and_shows_the_result():
    at = _app().run()
    at.switch_page("pages/2_Plan.py").run()
    at.slider(key="social").set_value(90)
    _train(at, episodes=5)
    out = _state(at).result
    assert out is not None and out.plan.settings["weights"]["social"] == 90
    assert len(out.plan.training["episode_rewards"]) == 5
    assert [m.label for m in at.metric][:3] == ["Makespan (time units)", "Person idle (time units)",
                                                "Cobot idle (time units)"]   # SPEC §2.6 KPIs first
    assert len(at.metric) >= 12 and "Cycle cost (points)" in [m.label for m in at.metric]
    assert not any("redraw" in m.value for m in at.markdown)     # no stray text from Streamlit's magic
    specs = _plotly_specs(at)
    gantts = [s for s in specs if s["layout"]["title"]["text"].startswith(("Learned", "Copilot"))]
    assert len(gantts) >= 2 and {y for t in gantts[0]["data"] for y in t["y"]} <= {"Person", "Cobot"}
    assert any([t.get("name") for t in s["data"]] == ["person", "cobot", "total"] for s in specs)
    assert {b.label for b in at.download_button} == {"Plan (CSV) · electric_meter", "Plan (JSON) · electric_meter",
                                                     "Report (HTML) · electric_meter",
                                                     "Trained agents · electric_meter"}
    assert all(m.help for m in at.metric) and at.metric[0].value.replace(",", "").isdigit()
    sequences = [d.value for d in at.dataframe if list(d.value.columns[:3]) == ["#", "id", "component"]]
    assert len(sequences) >= 2 and sum(len(v) for v in sequences[:2]) == len(out.plan.attempts)
    captions = " ".join(c.value for c in at.caption)             # makespan and total time told apart
    assert "The makespan is when the last task ends" in captions and "total time adds up" in captions
    assert "kept in the history as run #1" in " ".join(c.value for c in at.caption)
    assert not [w for w in at.warning if "Out of date" in w.value]
    # another product, and another setting: the result is marked out of date, in one line
    at.switch_page("pages/1_Product.py").run()
    at.selectbox(key="case_study").select_index(1)
    at.button(key="open_case").click().run()
    at.switch_page("pages/2_Plan.py").run()
    stale = [w.value for w in at.warning if "Out of date" in w.value]
    assert len(stale) == 1 and "for electric_meter, not for the current product hard_disk_drive" in stale[0]
    assert at.header[0].value == "Result for electric_meter"
    assert any("result for **electric_meter**" in c.value and "not the current product" in c.value
               for c in at.caption)
    table = _table(at, "KPI")
    assert {"learned plan", "copilot alone"} <= set(table.columns)
    assert "exact plan" in table.columns and out.exact.plan is not None
    assert any(s["layout"]["title"]["text"].startswith("Exact plan") for s in specs)
    # the plan handed over is the best of the three (SPEC §5), and the page says which it is in one line
    assert out.plan.kpis["episode_reward"] >= max(out.exact.plan.kpis["episode_reward"],
                                                  out.learned_plan.kpis["episode_reward"],
                                                  out.copilot_plan.kpis["episode_reward"]) - 1e-9
    assert any(s.value.startswith("**The plan: the ") for s in at.success)


def test_plan_page_stop_button_ends_a_long_run(monkeypatch):
    from dataclasses import replace
    from hrc_core.dashboard import app_state
    # early stopping would end the meter's run by itself within seconds: on a loaded machine that can come
    # before the click below is handled, and the run would not be the button's to stop. The run trains in
    # another process (forkserver), so the setting itself must say so: patching a class here would not reach it.
    settings_of = app_state.settings_from_inputs
    monkeypatch.setattr(app_state, "settings_from_inputs",
                        lambda inputs, product=None: (lambda c, t: (c, replace(t, early_stop=None)))(
                            *settings_of(inputs, product)))
    at = _app().run()
    at.switch_page("pages/2_Plan.py").run()
    at.number_input(key="episodes").set_value(100_000)
    at.button(key="train").click().run()
    _no_exception(at)
    assert at.button(key="train").disabled and len(at.get("progress")) == 1
    live = lambda: [s for s in _plotly_specs(at) if s["layout"]["title"]["text"] == "Reward per episode (live)"]  # noqa: E731
    deadline = time.time() + 60
    while _state(at).job.snapshot().episode < 2 and time.time() < deadline:
        time.sleep(0.2)
    at.run()
    assert len(live()) == 1 and len(live()[0]["data"][2]["y"]) >= 2     # the live curve once episodes are played
    assert len(at.get("progress")) == 1 and not any("curve appears" in c.value for c in at.caption)
    at.button(key="stop").click().run()
    deadline = time.time() + 60
    while _state(at).job is not None and time.time() < deadline:
        time.sleep(0.2)
        at.run()
    _no_exception(at)
    out = _state(at).result
    assert out.stopped and len(out.plan.training["episode_rewards"]) < 100_000
    assert "stopped early" in " ".join(c.value for c in at.caption)


def test_plan_inputs_survive_a_page_change():
    at = _app().run()
    at.switch_page("pages/2_Plan.py").run()
    at.slider(key="environmental").set_value(77).run()
    at.switch_page("pages/1_Product.py").run()
    at.switch_page("pages/2_Plan.py").run()
    assert at.slider(key="environmental").value == 77


def test_history_page_lists_reopens_compares_and_deletes():
    at = _app().run()
    at.switch_page("pages/3_History.py").run()
    _no_exception(at)
    assert "No runs yet" in at.info[0].value
    at.switch_page("pages/2_Plan.py").run()
    _train(at, episodes=3)
    at.slider(key="economic").set_value(100)
    _train(at, episodes=3)
    at.switch_page("pages/3_History.py").run()
    _no_exception(at)
    runs = _table(at, "run")
    assert runs["run"].tolist() == [2, 1] and runs["economic / social / environmental"].tolist()[0] == "100 / 50 / 50"
    assert len(at.metric) >= 12
    cards = [c for c in at.columns if len(c.metric)]       # four cards per row at most, so none is cut short
    assert sum(len(c.metric) for c in cards) == len(at.metric) and all(len(c.metric) == 1 for c in cards)
    assert min(c.proto.weight for c in cards) >= 1 / 4 - 1e-9
    assert "Plan (JSON)" in {b.label for b in at.download_button}
    at.segmented_control(key="history_view").set_value("Compare two runs").run()
    _no_exception(at)
    cmp = _table(at, "KPI")
    assert list(cmp.columns) == ["KPI", "unit", "better", "run #1", "run #2"]
    assert "Reward" not in set(cmp["KPI"]) and "Makespan" in set(cmp["KPI"])   # other importances
    assert any("Rewards are not compared" in c.value for c in at.caption)
    assert len([s for s in _plotly_specs(at) if s["layout"]["title"]["text"].startswith("Run #")]) == 2
    at.segmented_control(key="history_view").set_value("Open a run").run()
    at.selectbox(key="open_run").set_value(1).run()
    at.checkbox(key="h_confirm_delete").check().run()
    at.button(key="h_delete").click().run()
    _no_exception(at)
    assert _table(at, "run")["run"].tolist() == [2]


def test_history_page_reopens_a_product():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    at.file_uploader(key="upload").upload("disk.csv", DISK, "text/csv").run()
    at.switch_page("pages/2_Plan.py").run()
    _train(at, episodes=3)
    at.switch_page("pages/1_Product.py").run()
    at.selectbox(key="case_study").select_index(0)
    at.button(key="open_case").click().run()
    assert _state(at).product.product.n == 35
    at.switch_page("pages/3_History.py").run()
    at.button(key="h_use_product").click().run()
    _no_exception(at)
    assert _state(at).product.product.n == 15 and _state(at).product.data == DISK


def test_objective_and_cycle_weight_inputs_reach_the_settings():
    from hrc_core.dashboard.app_state import CYCLE_WEIGHT_HELP, default_inputs, settings_from_inputs
    inputs = default_inputs()
    assert inputs["objective"] == "cycle" and inputs["own_cycle_weight"] is False
    cell, _ = settings_from_inputs(inputs)
    assert cell.objective == "cycle" and cell.cycle_weight is None and cell.alphas.c == 1
    cell, _ = settings_from_inputs({**inputs, "own_cycle_weight": True, "cycle_weight": 4.0})
    assert cell.alphas.c == 4.0
    cell, _ = settings_from_inputs({**inputs, "objective": "thesis", "own_cycle_weight": True, "cycle_weight": 4.0})
    assert cell.alphas.c == 0.0
    assert "one unit of cycle time costs against one unit of quality" in CYCLE_WEIGHT_HELP
    with pytest.raises(ValueError, match="cycle weight"):
        settings_from_inputs({**inputs, "own_cycle_weight": True, "cycle_weight": -1.0})


def test_plan_page_has_the_objective_and_the_cycle_weight():
    at = _app().run()
    at.switch_page("pages/2_Plan.py").run()
    _no_exception(at)
    assert at.selectbox(key="objective").value == "cycle"
    weight = at.number_input(key="cycle_weight")
    assert weight.disabled and "one unit of cycle time costs against one unit of quality" in weight.help
    assert any("one unit of cycle time costs against one unit of quality" in c.value for c in at.caption)
    at.checkbox(key="own_cycle_weight").check().run()
    assert not at.number_input(key="cycle_weight").disabled
    at.number_input(key="cycle_weight").set_value(3.0).run()
    _no_exception(at)
    assert _state(at).inputs["cycle_weight"] == 3.0 and _state(at).inputs["own_cycle_weight"] is True


def test_result_staleness_names_the_product_and_the_settings_that_changed():
    from hrc_core.dashboard.app_state import result_staleness
    product = load_product(METER)
    job = TrainingJob(product, METER, CellSettings(), TrainingSettings(episodes=2), exact_seconds=0).start()
    assert job.join(60)
    out, inputs = job.result, {**default_inputs(), "episodes": 2}
    assert result_staleness(out, product, inputs) is None
    line = result_staleness(out, product, {**inputs, "social": 80, "skill": "high"})
    assert line.startswith("Out of date") and "weights" in line and "skill" in line
    edited = load_product(METER.replace(b"current bus bars", b"bus bars"))
    assert "earlier version of product" in result_staleness(out, edited, inputs)


def test_result_notes_explain_a_plan_where_the_cobot_does_nothing():
    from hrc_core.dashboard.app_state import result_notes
    from hrc_core.plan import Plan
    plan = Plan.from_json(json.dumps({"schema": "hrc-plan/1", "product": {"name": "m", "sha256": "", "components": 0},
                                      "settings": {"weights": {"economic": 0, "social": 0, "environmental": 100}},
                                      "attempts": [], "kpis": {"cobot_tasks": 0, "human_hazardous": 8}}))
    notes = result_notes(plan)
    assert len(notes) == 1 and "8 of them hazardous" in notes[0] and "environmental importance (100)" in notes[0]
    plan.kpis["cobot_tasks"] = 3
    assert result_notes(plan) == []


def test_time_left_follows_the_recent_rate_not_the_first_episodes():
    from hrc_core.dashboard.jobs import seconds_left
    # 10 fast episodes (0.1 s) then 10 slow ones (1 s): 20 done of 40
    times = [0.1 * i for i in range(1, 11)] + [1.0 + 1.0 * i for i in range(1, 11)]
    left = seconds_left(times, 20, 40, times[-1])
    assert 18 <= left <= 22          # the slow rate; the average (0.55 s/episode) would say 11 s
    assert seconds_left([], 0, 10, 0.0) == 0.0 * 10 or seconds_left([], 0, 10, 0.0) >= 0
    assert seconds_left(times, 40, 40, 5.0) == 0.0


@pytest.fixture(scope="module")
def meter_agents() -> bytes:
    job = TrainingJob(load_product(METER), METER, CellSettings(), TrainingSettings(episodes=3), exact_seconds=0)
    assert job.start().join(60)
    return job.result.agents


def test_plan_page_plans_with_uploaded_agents_and_refuses_another_products(meter_agents):
    at = _app().run()
    at.switch_page("pages/2_Plan.py").run()
    at.file_uploader(key="agents_upload").upload("meter-agents.pt", meter_agents, "application/octet-stream").run()
    at.button(key="plan_agents").click().run()
    _no_exception(at)
    out = _state(at).result
    assert out is not None and out.agents_source == "the file meter-agents.pt" and out.plan.training is None
    assert {a.decided_by for a in out.learned_plan.attempts} == {"rl"} and validate_plan(out.plan, out.product) == []
    assert out.plan.kpis["episode_reward"] >= out.learned_plan.kpis["episode_reward"]     # the best is handed over
    assert any("no training here" in c.value and "run #1" in c.value for c in at.caption)
    # the same agents on another product: refused, the result stays
    at.switch_page("pages/1_Product.py").run()
    at.selectbox(key="case_study").select_index(1)
    at.button(key="open_case").click().run()
    at.switch_page("pages/2_Plan.py").run()
    at.file_uploader(key="agents_upload").upload("meter-agents.pt", meter_agents, "application/octet-stream").run()
    at.button(key="plan_agents").click().run()
    _no_exception(at)
    assert any("cannot plan hard_disk_drive" in e.value and "another product" in e.value for e in at.error)
    assert _state(at).result is out


def test_live_cell_starts_with_uploaded_agents(meter_agents):
    at = _app().run()
    at.switch_page("pages/4_Live_cell.py").run()
    at.radio(key="live_source").set_value("Saved agents (a file), on the current product").run()
    assert at.button(key="live_start").disabled
    at.file_uploader(key="live_agents_upload").upload("a.pt", meter_agents, "application/octet-stream").run()
    at.button(key="live_start").click().run()
    _no_exception(at)
    session = at.session_state["hrc_live"]
    assert session.agents is not None and session.dispatcher.state()["in_progress"]


def test_bad_cells_are_marked_in_the_rows_with_problems():
    from hrc_core.dashboard.app_state import BAD_CELL_STYLE, highlighted_problem_rows, problem_cells
    from hrc_core.product import ProductError, parse_product
    bad = csv_bytes(set_cell(set_cell(mini_rows(), "3", "weight", "heavy"), "2", "origin", "7"))
    with pytest.raises(ProductError) as err:
        parse_product(bad)
    table = table_from_csv(bad)
    sub, cells = problem_cells(table, err.value.problems)
    assert sub["id"].tolist() == ["2", "3"] and {(0, "origin"), (1, "weight")} <= cells
    html = highlighted_problem_rows(table, err.value.problems).to_html()
    css = html.split("</style>")[0]
    cols = list(table.columns)
    assert BAD_CELL_STYLE.split(";")[0] in css
    assert f"_row0_col{cols.index('origin')}" in css and f"_row1_col{cols.index('weight')}" in css
    assert "_row0_col3," not in css and f"_row1_col{cols.index('origin')}" not in css
    assert highlighted_problem_rows(table, []) is None


def test_product_page_marks_the_bad_cells_of_a_refused_file_opened_in_the_editor():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    bad = csv_bytes(set_cell(mini_rows(), "3", "weight", "heavy"))
    at.file_uploader(key="upload").upload("broken.csv", bad, "text/csv").run()
    at.button(key="edit_refused").click().run()
    _no_exception(at)
    assert any("bad cells marked" in c.value for c in at.caption)
    marked = [d for d in at.dataframe if list(d.value.columns[:1]) == ["id"] and len(d.value) == 1]
    assert marked and marked[0].value["weight"].tolist() == ["heavy"]


def _grid_notes(at) -> list[str]:
    """The problems column of the editor as shown (the Styler's display values; the data stays empty)."""
    import pyarrow as pa
    styler = at.data_editor[0].proto.arrow_data.styler
    if not styler.display_values:
        return [""] * len(at.data_editor[0].value)
    shown = pa.ipc.open_stream(styler.display_values).read_all().to_pandas()
    return shown.iloc[:, 0].fillna("").astype(str).tolist()


def test_the_grid_names_a_bad_rows_problem_in_its_problems_column_and_the_product_has_no_such_column():
    at = _app().run()
    at.switch_page("pages/1_Product.py").run()
    key = f"editor-{_state(at).product.editor_version}"
    widget_id = at.data_editor[0].proto.id
    assert _grid_notes(at) == [""] * 35
    at.session_state[key] = {"edited_rows": {4: {"strength": "abc"}}, "added_rows": [], "deleted_rows": []}
    at.run()
    _no_exception(at)
    notes = _grid_notes(at)
    assert notes[4] == "strength: 'abc' is not a number" and notes[:4] + notes[5:] == [""] * 34
    styles = at.data_editor[0].proto.arrow_data.styler.styles
    assert "_row4_col0" in styles and "#F8D7DA" in styles and "_row3_col0" not in styles
    assert at.data_editor[0].value["problems"].tolist() == [""] * 35      # the data given to the grid: unchanged
    assert at.data_editor[0].proto.id == widget_id                         # so the widget (and its edits) is kept
    slot = _state(at).product
    assert slot.draft_data.decode().splitlines()[0] == METER.decode().splitlines()[0]   # no problems column
    assert "abc" in slot.draft_data.decode() and slot.data == METER
    at.session_state[key] = {"edited_rows": {4: {"strength": "3"}}, "added_rows": [], "deleted_rows": []}
    at.run()
    _no_exception(at)
    assert _grid_notes(at) == [""] * 35 and at.data_editor[0].proto.id == widget_id
    assert _state(at).product.product.components[4].strength == 3.0
    assert "problems" not in table_from_csv(_state(at).product.data).columns
    # a row added and one deleted: the notes stay at their rows, the added row is read back without the column
    at.session_state[key] = {"edited_rows": {4: {"strength": "abc"}}, "added_rows": [{"id": "99", "problems": "x"}],
                             "deleted_rows": [34]}
    at.run()
    _no_exception(at)
    notes = _grid_notes(at)
    assert notes[4] == "strength: 'abc' is not a number" and at.data_editor[0].proto.id == widget_id
    draft = table_from_csv(_state(at).product.draft_data)
    assert "problems" not in draft.columns and draft["id"].tolist()[-2:] == ["34", "99"]


def test_no_developer_note_is_written_on_the_pages():
    # a bare string after the imports of app.py is written out by Streamlit's magic on every page
    at = _app().run()
    for page in (None, "pages/2_Plan.py"):
        if page:
            at.switch_page(page).run()
        assert not [m.value for m in at.markdown if "Every file of pages" in m.value]


def _store_run(store, data: bytes, name: str, study: str = "", played: int = 100, asked: int = 300) -> int:
    """A finished run written straight into the history (a greedy plan of ``data`` that says it trained
    ``played`` of ``asked`` episodes), as the Plan page or a study would have stored it."""
    from hrc_core.cell import Cell
    from hrc_core.plan import episode_plan
    from hrc_core.policies import make_policy
    from hrc_core.product import parse_product
    cell = Cell(parse_product(data, name), CellSettings())
    doc = json.loads(episode_plan(cell.run(make_policy("greedy", cell)), {"episodes": asked}).to_json())
    doc["training"] = {"episode_rewards": [1.0] * played, "wall_seconds": 1.0}
    training = {"episodes": asked, **({"study": study} if study else {})}
    return store.add_run(product_name=name, product_csv=data, cell_settings=doc["settings"],
                         training_settings=training, plan_json=json.dumps(doc), kpis=doc["kpis"])


def test_history_groups_a_studys_runs_names_their_product_and_filters():
    from hrc_core.store import open_store
    store = open_store()
    template = (DATA / "template.csv").read_bytes()
    mine = _store_run(store, METER, "electric_meter", played=100, asked=300)
    study = [_store_run(store, template, "laptop", study="weights simplex of laptop", played=40, asked=40)
             for _ in range(3)]
    at = _app().run()
    at.switch_page("pages/3_History.py").run()
    _no_exception(at)
    groups = _table(at, "made by")
    assert groups[["made by", "product", "runs"]].values.tolist() == [
        ["weights simplex of laptop", "laptop", 3], ["the Plan page", "electric_meter", 1]]
    runs = _table(at, "run").set_index("run")
    assert runs.loc[mine, "episodes"] == "100 of 300" and runs.loc[study[0], "episodes"] == "40"
    assert runs.loc[study[0], "product"] == "laptop" and runs.loc[study[0], "time unit"] == "s"
    at.selectbox(key="history_group").set_value("weights simplex of laptop").run()
    _no_exception(at)
    assert sorted(_table(at, "run")["run"]) == sorted(study)
    at.selectbox(key="history_group").set_value("all runs").run()
    at.text_input(key="history_filter").set_value("meter").run()
    assert _table(at, "run")["run"].tolist() == [mine]
    assert any("trained for 100 of 300 episodes" in c.value for c in at.caption)       # the opened run
    at.text_input(key="history_filter").set_value("no such product").run()
    assert any("No run matches" in i.value for i in at.info)


def test_a_page_opened_without_its_sessions_address_says_how_work_is_found_again():
    # /Plan without ?s= gave an empty session without a word
    at = AppTest.from_file(APP, default_timeout=30)
    at.switch_page("pages/2_Plan.py").run()
    _no_exception(at)
    assert any("A new session" in c.value and "?s=" in c.value for c in at.caption)
    at.run()
    assert not any("A new session" in c.value for c in at.caption)        # said once
    lost = AppTest.from_file(APP, default_timeout=30)
    lost.query_params["s"] = "x" * 32                                      # a key that opens nothing
    lost.switch_page("pages/2_Plan.py").run()
    _no_exception(lost)
    assert any("was not found" in c.value and "History page keeps every finished run" in c.value
               for c in lost.caption)
