"""The plan (SPEC §5): JSON both ways, CSV export, KPIs and the validator."""
from __future__ import annotations

import csv
import io
import json
from dataclasses import replace

import pytest

from conftest import HEADER, csv_bytes, mini_rows
from hrc_core.cell import Cell
from hrc_core.generate import generate_product
from hrc_core.plan import SCHEMA, Plan, PlanError, compute_kpis, episode_plan, safe_cell, validate_plan
from hrc_core.policies import make_policy
from hrc_core.product import parse_product
from hrc_core.settings import CellSettings


@pytest.fixture(scope="module")
def product():
    return generate_product(20, seed=11)


@pytest.fixture(scope="module")
def plan(product):
    cell = Cell(product, CellSettings(variable_times=True, failures=True))
    return episode_plan(cell.run(make_policy("greedy", cell), seed=4), {"policy": "greedy", "seed": 4})


def test_json_has_the_spec_shape(plan):
    d = json.loads(plan.to_json())
    assert d["schema"] == SCHEMA
    assert set(d) >= {"schema", "product", "settings", "attempts", "kpis", "training"}
    assert set(d["product"]) == {"name", "sha256", "components"}
    assert set(d["settings"]) >= {"weights", "alphas", "skill", "thresholds", "outcome_model",
                                  "variable_times", "failures"}
    assert set(d["settings"]["alphas"]) == {"q", "t", "H", "E", "tool", "e", "p", "c"}
    assert d["settings"]["objective"] == "cycle" and d["settings"]["alphas"]["c"] == 1.0
    assert set(d["kpis"]) == {"makespan", "total_time", "quality", "tool_changes", "cobot_tasks",
                              "human_hazardous", "human_ergonomic", "failures", "episode_reward",
                              "cycle_cost", "human_idle", "cobot_idle", "interrupted", "deviations"}
    a = d["attempts"][0]
    assert set(a) == {"task", "operator", "start", "end", "completed", "outcome", "quality", "reward",
                      "tool_change", "decided_by"}
    assert isinstance(a["task"], str)


def test_json_round_trip(plan, product):
    again = Plan.from_json(plan.to_json())
    assert again.attempts == plan.attempts
    assert again.kpis == plan.kpis
    assert validate_plan(again, product) == []


def test_unreadable_plan_files_are_refused():
    with pytest.raises(PlanError, match="not a JSON"):
        Plan.from_json("{nope")
    with pytest.raises(PlanError) as info:
        Plan.from_json(json.dumps({"schema": "other", "attempts": [{"task": "1"}]}))
    cols = {p.column for p in info.value.problems}
    assert {"schema", "product", "start", "operator"} <= cols


def test_bad_attempt_fields_named():
    d = {"schema": SCHEMA, "product": {}, "settings": {}, "kpis": {},
         "attempts": [{"task": "1", "operator": "robot", "start": "x", "end": 1, "completed": 1,
                       "outcome": "done", "quality": 1, "reward": 1, "tool_change": False,
                       "decided_by": "me"}]}
    with pytest.raises(PlanError) as info:
        Plan.from_dict(d)
    got = {(p.id, p.column) for p in info.value.problems}
    assert {("attempt 1", "operator"), ("attempt 1", "start"), ("attempt 1", "completed"),
            ("attempt 1", "decided_by")} <= got


def test_csv_one_row_per_attempt_and_formulas_neutralised():
    rows = mini_rows()
    rows[3][1] = "=HYPERLINK(\"x\")"
    rows[2][1] = "+1"
    p = parse_product(csv_bytes(rows))
    cell = Cell(p)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    out = list(csv.DictReader(io.StringIO(plan.to_csv(p))))
    assert len(out) == len(plan.attempts)
    names = {r["task"]: r["name"] for r in out}
    assert names["4"] == "'=HYPERLINK(\"x\")" and names["3"] == "'+1"
    assert float(out[0]["reward"]) == pytest.approx(plan.attempts[0].reward)


@pytest.mark.parametrize("text,expected", [("=1+1", "'=1+1"), ("-2", "'-2"), ("@x", "'@x"),
                                           ("\tx", "'\tx"), ("ok", "ok"), ("", "")])
def test_safe_cell(text, expected):
    assert safe_cell(text) == expected


def test_kpis_by_hand():
    rows = mini_rows()
    p = parse_product(csv_bytes(rows))
    cell = Cell(p)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    k = plan.kpis
    person = [a for a in plan.attempts if a.operator == "human" and a.completed]
    assert k["makespan"] == max(a.end for a in plan.attempts)
    assert k["cobot_tasks"] == sum(1 for a in plan.attempts if a.operator == "cobot" and a.completed)
    haz = {"1": 0, "2": 0, "3": 1, "4": 0}
    ergo = {"1": 0, "2": 0, "3": 0.5, "4": 1}
    assert k["human_hazardous"] == sum(haz[a.task] for a in person)
    assert k["human_ergonomic"] == sum(ergo[a.task] for a in person)
    # objective cycle (the default): the makespan costs alpha_c = 1 per table unit
    assert k["cycle_cost"] == pytest.approx(k["makespan"])
    assert k["episode_reward"] == pytest.approx(sum(a.reward for a in plan.attempts) - k["makespan"])
    for op in ("human", "cobot"):
        busy = sum(a.end - a.start for a in plan.attempts if a.operator == op)
        assert k[f"{op}_idle"] == pytest.approx(k["makespan"] - busy)
    thesis = episode_plan(Cell(p, CellSettings(objective="thesis")).run(make_policy("greedy", cell)))
    assert thesis.kpis["cycle_cost"] == 0 and thesis.settings["alphas"]["c"] == 0
    assert thesis.kpis["episode_reward"] == pytest.approx(sum(a.reward for a in thesis.attempts))


# ---------------------------------------------------------------- the validator catches
def tampered(plan, k, **changes):
    attempts = list(plan.attempts)
    attempts[k] = attempts[k]._replace(**changes)
    return replace(plan, attempts=attempts)


def test_valid_plan_passes(plan, product):
    assert validate_plan(plan, product) == []


def test_wrong_reward(plan, product):
    bad = tampered(plan, 0, reward=plan.attempts[0].reward + 1)
    assert any(p.column == "reward" for p in validate_plan(bad, product))


def test_wrong_kpi(plan, product):
    bad = replace(plan, kpis={**plan.kpis, "makespan": plan.kpis["makespan"] + 1})
    assert any(p.column == "kpis.makespan" for p in validate_plan(bad, product))


def test_missing_component(plan, product):
    k = next(i for i, a in enumerate(plan.attempts) if a.completed)
    attempts = plan.attempts[:k] + plan.attempts[k + 1:]
    probs = validate_plan(replace(plan, attempts=attempts), product)
    assert probs


def test_overlap(product):
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    person = [i for i, a in enumerate(plan.attempts) if a.operator == "human"]
    k = person[1]
    a = plan.attempts[k]
    prev = plan.attempts[person[0]]
    bad = tampered(plan, k, start=prev.end - 0.5, end=prev.end - 0.5 + a.duration)
    assert any("busy" in p.message or "start" == p.column for p in validate_plan(bad, product))


def test_start_before_eligible(product):
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    last = plan.attempts[-1]        # the origin comes last: it is not eligible at t = 0
    moved = last._replace(start=0.0, end=last.duration)
    attempts = [moved] + plan.attempts[:-1]
    probs = validate_plan(replace(plan, attempts=attempts), product)
    assert any("cannot start" in p.message or "busy" in p.message for p in probs)


def test_wrong_duration(product):
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    last = plan.attempts[-1]
    bad = tampered(plan, len(plan.attempts) - 1, end=last.end + 7)
    assert any(p.column == "end" for p in validate_plan(bad, product))


def test_wrong_tool_change(product):
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    k = next(i for i, a in enumerate(plan.attempts) if a.operator == "human" and a.completed)
    bad = tampered(plan, k, tool_change=not plan.attempts[k].tool_change)
    assert any(p.column == "tool_change" for p in validate_plan(bad, product))


def test_impossible_outcome(product):
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    k = next(i for i, a in enumerate(plan.attempts) if a.completed)
    bad = tampered(plan, k, outcome="infeasible", completed=False, reward=-10.0)
    assert any(p.column == "outcome" for p in validate_plan(bad, product))


def test_failed_without_failures_setting(product):
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("greedy", cell)))
    k = next(i for i, a in enumerate(plan.attempts) if a.operator == "cobot" and a.completed)
    bad = tampered(plan, k, outcome="failed", completed=False, reward=-10.0)
    assert any(p.column == "outcome" for p in validate_plan(bad, product))


def test_plan_for_another_product(plan):
    other = generate_product(20, seed=12)
    probs = validate_plan(plan, other)
    assert any(p.column == "product.sha256" for p in probs)


def test_kpis_count_tool_changes_in_sequence(product):
    cell = Cell(product)
    plan = episode_plan(cell.run(make_policy("random", cell, 3), seed=3))
    assert compute_kpis(product, plan.attempts)["tool_changes"] == sum(a.tool_change for a in plan.attempts)


def test_zero_length_attempts_of_a_measured_log_validate(product):
    from hrc_core.dispatch import Dispatcher
    d = Dispatcher(product)
    first = d.start()
    d.report("human", first["human"], "done", 0.0)        # reported at once
    while not d.finished:
        end, op = min((a.end, op) for op, a in enumerate(d.ep.current) if a is not None)
        a = d.ep.current[op]
        d.report(("human", "cobot")[op], d.cell.task_id(a.task), "done" if a.completed else "failed", end)
    assert validate_plan(d.to_plan(), product) == []


# ---------------------------------------------------------------- hrc-plan/2 (SPEC §2.6)
def as_v1(plan):
    """The plan as an hrc-plan/1 file would have it: no objective, no alpha_c, no new KPIs."""
    d = json.loads(plan.to_json())
    d["schema"] = "hrc-plan/1"
    for key in ("objective", "cycle_weight"):
        d["settings"].pop(key)
    d["settings"]["alphas"].pop("c")
    for key in ("cycle_cost", "human_idle", "cobot_idle"):
        d["kpis"].pop(key)
    return d


def test_v1_plans_load_and_validate_as_objective_thesis(product):
    cell = Cell(product, CellSettings(objective="thesis"))
    thesis = episode_plan(cell.run(make_policy("greedy", cell)))
    old = Plan.from_dict(as_v1(thesis))
    assert old.schema == "hrc-plan/1" and old.settings["objective"] == "thesis"
    assert validate_plan(old, product) == []
    # a v1 file whose episode reward were charged the cycle is wrong
    cycle = episode_plan(Cell(product).run(make_policy("greedy", cell)))
    bad = Plan.from_dict(as_v1(cycle))
    assert {p.column for p in validate_plan(bad, product)} == {"kpis.episode_reward"}


def test_v2_checks_the_cycle_kpis(plan, product):
    for key in ("cycle_cost", "human_idle", "cobot_idle"):
        bad = replace(plan, kpis={**plan.kpis, key: plan.kpis[key] + 1})
        assert [p.column for p in validate_plan(bad, product)] == [f"kpis.{key}"]
    cheap = replace(plan, kpis={**plan.kpis, "episode_reward": plan.kpis["episode_reward"] + plan.kpis["cycle_cost"]})
    assert [p.column for p in validate_plan(cheap, product)] == ["kpis.episode_reward"]


def test_v2_plans_obey_the_cobot_mode_rule():
    """The pcb (the only task at first) is Medium: the cobot may not start it at 0 (Algorithm 2)."""
    from conftest import set_cell
    rows = set_cell(mini_rows(), "4", "strength", "10")
    p = parse_product(csv_bytes(rows))
    cell = Cell(p)
    ep = cell.episode()
    ep.start(1, 3, "random")                        # the cobot, bypassing the simulator's offer
    greedy = make_policy("greedy", cell)
    while not ep.done:
        ep.advance()
        ep.offer(greedy)
    plan = episode_plan(ep)
    problems = validate_plan(plan, p)
    assert [(pr.id, pr.column) for pr in problems] == [("attempt 1", "start")]
    assert "inactive" in problems[0].message
    # the thesis's plan files predate the rule
    thesis = episode_plan(Cell(p, CellSettings(objective="thesis")).run(greedy))
    assert validate_plan(thesis, p) == []
    old = dict(as_v1(plan), kpis={**as_v1(plan)["kpis"],
                                  "episode_reward": sum(a.reward for a in plan.attempts)})
    assert validate_plan(Plan.from_dict(old), p) == []


def test_csv_idle_before_sums_to_the_idle_kpis(plan, product):
    rows = list(csv.DictReader(io.StringIO(plan.to_csv(product))))
    assert len(rows) == len(plan.attempts)
    for op in ("human", "cobot"):
        mine = [r for r in rows if r["operator"] == op]
        tail = plan.kpis["makespan"] - max(float(r["end"]) for r in mine)
        assert sum(float(r["idle_before"]) for r in mine) + tail == pytest.approx(plan.kpis[f"{op}_idle"])
    assert any(float(r["idle_before"]) > 0 for r in rows)
