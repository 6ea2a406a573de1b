"""Live dispatch (SPEC §7): modes, failures, overrides, errors, resume, and the same rules as the cell."""
from __future__ import annotations

import copy
import json

import pytest

from conftest import DATA
from hrc_core import Cell, CellSettings, load_product, validate_plan
from hrc_core.cell import COBOT, HUMAN
from hrc_core.dispatch import Dispatcher, DispatchError
from hrc_core.policies import Copilot
from hrc_core.training import TrainingSettings, train, trained_plan


@pytest.fixture(scope="module")
def meter():
    return load_product(DATA / "electric_meter.csv")


def run_nominal(d: Dispatcher, limit: int = 500) -> None:
    """Report every assignment done at its nominal end, the earliest first (the person on ties)."""
    d.start()
    for _ in range(limit):
        if d.finished:
            return
        ends = [(a.end, op) for op, a in enumerate(d.ep.current) if a is not None]
        end, op = min(ends)
        a = d.ep.current[op]
        d.report(("human", "cobot")[op], d.cell.task_id(a.task), "done" if a.completed else "failed", end)
    raise AssertionError("the run did not end")


def test_start_shape(meter):
    d = Dispatcher(meter)
    first = d.start()
    assert set(first) == {"human", "cobot"}
    assert all(v is None or isinstance(v, str) for v in first.values())
    assert first["human"] is not None
    assert len(d.state()["reasons"]["human"]) >= 1


def test_copilot_dispatch_follows_the_cells_rules_exactly(meter):
    d = Dispatcher(meter)
    run_nominal(d)
    cell = Cell(meter)
    sim = cell.run(Copilot(cell))
    assert [(a.task, a.operator, a.start, a.end, a.outcome) for a in d.ep.attempts] == \
           [(a.task, a.operator, a.start, a.end, a.outcome) for a in sim.attempts]
    plan = d.to_plan()
    assert validate_plan(plan, meter) == []


def test_trained_agents_dispatch_like_their_plan_and_give_reasons(meter):
    cell = Cell(meter)
    trained, res = train(cell, TrainingSettings(episodes=10))
    d = Dispatcher(meter, trained)
    d.start()
    reasons = d.state()["reasons"]["human"]
    waits = reasons and reasons[0]["task"] == "(wait)"
    tasks = reasons[1:] if waits else reasons
    assert 1 <= len(tasks) <= 3 and all(r["q_value"] is not None for r in reasons)
    qs = [r["q_value"] for r in tasks]
    assert qs == sorted(qs, reverse=True)
    assert d.assignments()["human"] == (None if waits else tasks[0]["task"])
    d2 = Dispatcher(meter, trained)
    run_nominal(d2)
    plan = trained_plan(trained, res)
    assert [(a.task, a.operator, a.start) for a in d2.to_plan().attempts] == \
           [(a.task, a.operator, a.start) for a in plan.attempts]


def test_cobot_failure_moves_the_task_to_the_person(meter):
    d = Dispatcher(meter)
    first = d.start()
    cobot_task = first["cobot"]
    assert cobot_task is not None
    d.report("cobot", cobot_task, "failed", 1.5)
    i = meter.index(cobot_task)
    assert d.ep.closed[COBOT] & (1 << i)
    assert d.assignments()["cobot"] != cobot_task
    log = d.state()["log"]
    assert log[-1]["outcome"] == "failed" and log[-1]["reward"] == -10.0 and log[-1]["end"] == 1.5


def test_measured_times_and_reported_failures_make_a_valid_log(meter):
    d = Dispatcher(meter)
    d.start()
    t = 0.0
    for _ in range(400):
        if d.finished:
            break
        ops = [op for op in ("human", "cobot") if d.assignments()[op] is not None]
        op = ops[0]
        t += 0.7
        task = d.assignments()[op]
        outcome = "failed" if (op == "human" and t < 2) else "done"
        d.report(op, task, outcome, t)
    assert d.finished
    plan = d.to_plan()
    assert plan.settings["measured"] is True
    assert validate_plan(plan, meter) == []


def test_override_is_recorded_as_person(meter):
    d = Dispatcher(meter)
    d.start()
    while not d.state()["eligible"]:            # go on until a task is open and unassigned
        end, op = min((a.end, op) for op, a in enumerate(d.ep.current) if a is not None)
        d.report(("human", "cobot")[op], d.cell.task_id(d.ep.current[op].task), "done", end)
    choice = d.state()["eligible"][0]
    after = d.override("human", choice)
    assert after["human"] == choice
    assert d.ep.current[HUMAN].decided_by == "person"
    d.report("human", choice, "done")
    assert d.state()["log"][-1]["decided_by"] == "person"


@pytest.mark.parametrize("call", [
    lambda d, a: d.report("human", a["cobot"], "done"),          # not assigned to that operator
    lambda d, a: d.report("human", "no-such-task", "done"),     # unknown
    lambda d, a: d.report("robot", a["human"], "done"),          # unknown operator
    lambda d, a: d.report("human", a["human"], "finished"),      # bad outcome
    lambda d, a: d.report("human", a["human"], "done", -5),      # before it started
    lambda d, a: d.override("human", a["cobot"]),                # in progress by the cobot
    lambda d, a: d.start(),                                      # twice
])
def test_impossible_calls_raise_and_change_nothing(meter, call):
    d = Dispatcher(meter)
    a = d.start()
    before = json.dumps(d.state(), sort_keys=True)
    with pytest.raises(DispatchError):
        call(d, a)
    assert json.dumps(d.state(), sort_keys=True) == before


def test_already_done_is_refused(meter):
    d = Dispatcher(meter)
    a = d.start()
    d.report("human", a["human"], "done")
    with pytest.raises(DispatchError, match="already done"):
        d.report("human", a["human"], "done")


def test_report_before_start_is_refused(meter):
    with pytest.raises(DispatchError, match="start"):
        Dispatcher(meter).report("human", "1", "done")


def test_resume_gives_the_same_session(meter):
    d = Dispatcher(meter, settings=CellSettings(skill="high"))
    a = d.start()
    d.report("human", a["human"], "done", 2.0)
    saved = json.loads(json.dumps(d.to_dict()))
    again = Dispatcher.resume(meter, copy.deepcopy(saved))
    assert again.state() == d.state() and again.assignments() == d.assignments()
    with pytest.raises(DispatchError, match="another product"):
        Dispatcher.resume(load_product(DATA / "hard_disk_drive.csv"), saved)


def test_the_spec_api_example(meter):
    import hrc_core
    d = hrc_core.Dispatcher(meter)
    first = d.start()
    after_fail = d.report("cobot", first["cobot"], "failed")
    assert set(after_fail) == {"human", "cobot"} and after_fail["cobot"] != first["cobot"]
    d.report("human", first["human"], "done")
    st = d.state()
    assert set(st) >= {"done", "in_progress", "eligible", "log"}
    assert st["done"] == [first["human"]] and len(st["log"]) == 2


@pytest.mark.parametrize("time", [float("nan"), float("inf"), float("-inf"), "abc", "nan", object(), [1],
                                  True, 1e308, -1.0])
@pytest.mark.parametrize("action", ["report", "override"])
def test_times_that_are_not_finite_seconds_are_refused_and_change_nothing(meter, action, time):
    """nan used to be stored and break the session for ever, inf broke to_json, "abc" raised ValueError."""
    d = Dispatcher(meter)
    a = d.start()
    d.report("human", a["human"], "done", 3.0)
    before = json.dumps(d.to_dict(), sort_keys=True)
    if action == "report":
        op = next(o for o, t in d.assignments().items() if t is not None)
        call = lambda: d.report(op, d.assignments()[op], "done", time)          # noqa: E731
    else:
        from hrc_core.dashboard.live import override_options
        while not any(override_options(d, o) for o in ("human", "cobot")):
            op = next(o for o, t in d.assignments().items() if t is not None)
            d.report(op, d.assignments()[op], "done")
        before = json.dumps(d.to_dict(), sort_keys=True)
        op = next(o for o in ("human", "cobot") if override_options(d, o))
        call = lambda: d.override(op, override_options(d, op)[0], time)          # noqa: E731
    with pytest.raises(DispatchError, match="time must be"):
        call()
    assert json.dumps(d.to_dict(), sort_keys=True) == before
    d.to_plan().to_json()                                                        # still writable
    assert Dispatcher.resume(meter, d.to_dict()).state() == d.state()            # and resumable


def test_rolling_mode_dispatches_a_valid_run_and_resumes_the_same(meter):
    d = Dispatcher(meter, mode="rolling")
    first = d.start()
    assert any(first.values()) and d.to_dict()["mode"] == "rolling"
    for _ in range(4):
        a = next(a for a in d.ep.current if a is not None)
        d.report(("human", "cobot")[a.operator], d.cell.task_id(a.task), "done", a.end)
    again = Dispatcher.resume(meter, copy.deepcopy(d.to_dict()))
    assert again.mode == "rolling" and again.assignments() == d.assignments()
    with pytest.raises(DispatchError, match="mode"):
        Dispatcher(meter, mode="mpc")
