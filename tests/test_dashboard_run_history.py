"""hrc_core.dashboard.run_history: stored runs reopened, and the History's rows, labels, groups and filter."""
from __future__ import annotations

import json

from conftest import DATA
from hrc_core.dashboard.jobs import COPILOT, LEARNED, OPTIMUM
from hrc_core.dashboard.run_history import reopen_run, run_rows
from hrc_core.product import load_product

METER = (DATA / "electric_meter.csv").read_bytes()


class _Record:   # the fields of store.RunRecord that reopen_run reads
    def __init__(self, **kw):
        self.__dict__.update(kw)


def test_reopen_run_rebuilds_the_product_the_plan_and_the_compared_kpis():
    from hrc_core import Cell, episode_plan, make_policy
    product = load_product(METER)
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("greedy", cell)), {"policy": "greedy"})
    record = _Record(id=7, product_csv=METER, product_name="electric_meter", plan_json=plan.to_json(),
                     comparisons={"copilot": {"makespan": 1.0}, "exact": {"kpis": {"makespan": 0.5},
                                                                          "message": "proven optimal"}},
                     agents=b"a")
    run = reopen_run(record)
    assert run.label == "run #7" and run.product.ids == product.ids and run.plan.kpis == plan.kpis
    assert run.kpis_by_plan == {LEARNED: plan.kpis, COPILOT: {"makespan": 1.0}, OPTIMUM: {"makespan": 0.5}}
    assert run.exact_message == "proven optimal" and run.agents == b"a" and run.product_csv == METER
    bare = reopen_run(_Record(**{**record.__dict__, "comparisons": None}), "mine")
    assert bare.label == "mine" and bare.kpis_by_plan == {LEARNED: plan.kpis} and bare.exact_message == "not recorded"


def test_run_rows_one_row_per_summary():
    import datetime as dt
    s = _Record(id=3, created_at=dt.datetime(2026, 1, 2, 3, 4, 5), product_name="meter", components=35,
                weights={"economic": 50, "social": 40, "environmental": 10}, skill="medium", episodes=300,
                kpis={"makespan": 40.0, "episode_reward": 12.345}, stopped=True)
    table = run_rows([s])
    assert table.iloc[0].to_dict() == {
        "run": 3, "when (UTC)": "2026-01-02 03:04:05", "product": "meter", "components": 35,
        "economic / social / environmental": "50 / 40 / 10", "skill": "medium", "episodes": "300",
        "makespan": 40.0, "reward (own importances)": 12.35, "stopped early": "yes"}
    berlin = run_rows([s], timezone="Europe/Berlin").iloc[0].to_dict()
    assert berlin["when (Europe/Berlin)"] == "2026-01-02 04:04:05"
    assert run_rows([]).empty


def test_the_history_names_a_study_groups_its_runs_and_says_how_many_episodes_were_played(tmp_path):
    # 66 runs of a study all read "product", in one flat list; a run stopped at 100 of 300 episodes read "300"
    from hrc_core.dashboard.run_history import PLAN_PAGE, filter_runs, run_details, run_groups, run_label
    from hrc_core.store import open_store
    store = open_store(f"sqlite:///{tmp_path / 'runs.sqlite'}")
    plan = {"schema": "hrc-plan/2", "product": {"name": "x", "components": 5}, "settings": {}, "attempts": [],
            "kpis": {"makespan": 3.0}, "training": {"episode_rewards": [1.0] * 100}}
    template = (DATA / "template.csv").read_bytes()
    made = dict(cell_settings={"weights": {"economic": 50, "social": 50, "environmental": 50}, "skill": "medium"},
                plan_json=json.dumps(plan), kpis={"makespan": 3.0}, components=5)
    a = store.add_run(product_name="laptop", product_csv=template, training_settings={"episodes": 300}, **made)
    b = store.add_run(product_name="laptop", product_csv=template,
                      training_settings={"episodes": 100, "study": "weights simplex of laptop"}, **made)
    c = store.add_run(product_name="electric_meter", product_csv=METER,
                      training_settings={"episodes": 100, "study": "weights simplex of laptop"},
                      **dict(made, plan_json=json.dumps(dict(plan, training=None))))
    runs = store.list_runs()
    details = run_details(store, [r.id for r in runs])
    assert details[a].played == 100 and details[a].study == "" and details[a].seconds
    assert details[b].study == "weights simplex of laptop" and details[c].played is None and not details[c].seconds
    table = run_rows(runs, details=details).set_index("run")
    assert table.loc[a, "episodes"] == "100 of 300" and table.loc[b, "episodes"] == "100"
    assert table.loc[a, "made by"] == PLAN_PAGE and table.loc[b, "made by"] == "weights simplex of laptop"
    assert table.loc[a, "time unit"] == "s" and table.loc[c, "time unit"] == "time units"
    assert "100 of 300 episodes" in run_label(runs[-1], details[a])
    groups = run_groups(runs, details)
    rows = groups[["made by", "product", "runs"]].values.tolist()
    assert sorted(rows[:2]) == [["weights simplex of laptop", "electric_meter", 1],
                                ["weights simplex of laptop", "laptop", 1]] and rows[2] == [PLAN_PAGE, "laptop", 1]
    assert [r.id for r in filter_runs(runs, details, "weights simplex of laptop")] == [c, b]
    assert [r.id for r in filter_runs(runs, details, PLAN_PAGE)] == [a]
    assert [r.id for r in filter_runs(runs, details, None, "METER")] == [c]
