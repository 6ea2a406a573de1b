"""Live dispatch (SPEC §7): modes, failures, overrides, errors, resume, and the same rules as the cell."""
from __future__ import annotations

import copy
import json
from concurrent.futures import Future

import pytest

from conftest import DATA
from hrc_core import Cell, CellSettings, load_product, validate_plan
from hrc_core.cell import COBOT, HUMAN
from hrc_core.dispatch import Dispatcher, DispatchError
from hrc_core.exact import RollingPlanner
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


# ---------------------------------------------------------------- repair mode (issue 13)
@pytest.fixture(scope="module")
def disk():
    return load_product(DATA / "hard_disk_drive.csv")


def finish_nominal(d: Dispatcher, limit: int = 500) -> None:
    """Report every assignment as the model has it (done, or failed where the operator cannot), earliest first."""
    for _ in range(limit):
        if d.finished:
            return
        end, op = min((a.end, op) for op, a in enumerate(d.ep.current) if a is not None)
        a = d.ep.current[op]
        d.report(("human", "cobot")[op], d.cell.task_id(a.task), "done" if a.completed else "failed", end)
    raise AssertionError("the run did not end")


def optimum(product, settings=None):
    from hrc_core.exact import solve
    return solve(Cell(product, settings or CellSettings()), time_limit=20, workers=1)


@pytest.mark.parametrize("name", ["disk", "meter"])
def test_repair_mode_starts_with_the_optimal_lists_and_plays_the_optimum_when_nothing_goes_wrong(name, request):
    from hrc_core.exact import optimal_lists
    product = request.getfixturevalue(name)
    res = optimum(product)
    assert res.status == "OPTIMAL"
    lists = optimal_lists(res)
    d = Dispatcher(product, mode="repair")
    assert d.state()["repair"]["planned"] == {"human": [product.ids[i] for i in lists[HUMAN]],
                                              "cobot": [product.ids[i] for i in lists[COBOT]]}
    first = d.start()
    at_zero = {("human", "cobot")[a.operator]: product.ids[a.task] for a in res.attempts if a.start == 0}
    assert first == {"human": at_zero.get("human"), "cobot": at_zero.get("cobot")}
    assert any(first.values())
    for op in ("human", "cobot"):
        if first[op] is not None:
            assert first[op] == d.state()["repair"]["planned"][op][0]
    finish_nominal(d)
    plan = d.to_plan()
    assert validate_plan(plan, product) == []
    for op, name in ((HUMAN, "human"), (COBOT, "cobot")):    # each operator does its list's tasks
        assert sorted(a.task for a in plan.attempts if a.operator == name) == sorted(product.ids[i] for i in lists[op])
    assert plan.kpis["episode_reward"] == pytest.approx(res.reward)
    assert {a.decided_by for a in plan.attempts} == {"optimal"}
    assert plan.settings["dispatcher"] == "repair" and plan.settings["repair_plan"] == "OPTIMAL"
    st = d.state()
    assert st["method"] == "repair" and st["repair"]["status"] == "OPTIMAL" and "proved" in st["repair"]["note"]
    assert st["repair"]["repairs"] == 0 and st["repair"]["fallbacks"] == 0


def test_repair_mode_moves_a_failed_cobot_task_to_the_person(meter):
    d = Dispatcher(meter, mode="repair")
    first = d.start()
    task = first["cobot"]
    i = meter.index(task)
    assert task is not None and d.cell.completes[HUMAN][i]
    d.report("cobot", task, "failed", 1.0)
    st = d.state()
    assert task not in st["repair"]["lists"]["cobot"] and st["repair"]["repairs"] >= 1
    assert task in st["repair"]["lists"]["human"] or d.assignments()["human"] == task
    finish_nominal(d)
    done = [a for a in d.to_plan().attempts if a.task == task and a.completed]
    assert len(done) == 1 and done[0].operator == "human" and done[0].decided_by == "optimal"
    assert validate_plan(d.to_plan(), meter) == []


def test_repair_mode_repairs_around_an_override(meter):
    d = Dispatcher(meter, mode="repair")
    d.start()
    for _ in range(50):                                  # until the person could be given a task of the cobot's list
        cobot_list = d.state()["repair"]["lists"]["cobot"]
        options = [t for t in d.state()["eligible"] if t in cobot_list and d.cell.completes[HUMAN][meter.index(t)]]
        if options:
            break
        end, op = min((a.end, op) for op, a in enumerate(d.ep.current) if a is not None)
        d.report(("human", "cobot")[op], d.cell.task_id(d.ep.current[op].task), "done", end)
    assert options, "no override was ever possible"
    task = options[0]
    displaced = d.assignments()["human"]
    after = d.override("human", task)
    assert after["human"] == task
    lists = d.state()["repair"]["lists"]
    assert task not in lists["human"] + lists["cobot"]             # the overridden task left the lists
    if displaced is not None:                                      # what the person was doing goes back to it
        assert lists["human"][0] == displaced or d.assignments()["cobot"] == displaced
    finish_nominal(d)
    plan = d.to_plan()
    assert validate_plan(plan, meter) == []
    by = {a.task: a.decided_by for a in plan.attempts if a.completed}
    assert by.pop(task) == "person" and set(by.values()) <= {"optimal", "fuzzy"} and "optimal" in by.values()
    assert sorted(a.task for a in plan.attempts if a.completed) == sorted(meter.ids)


def test_repair_session_resumes_without_solving_again_and_carries_on_the_same(meter, monkeypatch):
    d = Dispatcher(meter, mode="repair")
    first = d.start()
    d.report("cobot", first["cobot"], "failed", 2.0)
    op = next(o for o, t in d.assignments().items() if t is not None)
    d.report(op, d.assignments()[op], "done", 4.0)
    saved = json.loads(json.dumps(d.to_dict()))
    assert saved["mode"] == "repair" and saved["repair"]["lists"] is not None

    import hrc_core.exact

    def no_solve(*a, **k):
        raise AssertionError("resume solved again")
    monkeypatch.setattr(hrc_core.exact, "solve", no_solve)
    again = Dispatcher.resume(meter, copy.deepcopy(saved))
    assert again.mode == "repair" and again.state() == d.state() and again.assignments() == d.assignments()
    finish_nominal(d)
    finish_nominal(again)
    assert again.to_plan().attempts == d.to_plan().attempts


def test_an_old_saved_session_without_a_mode_still_resumes(meter):
    d = Dispatcher(meter)
    a = d.start()
    d.report("human", a["human"], "done", 3.0)
    old = d.to_dict()
    del old["mode"]
    again = Dispatcher.resume(meter, old)
    assert again.mode is None and again.method == "copilot" and again.state() == d.state()


@pytest.mark.parametrize("data", [
    lambda s: {**s, "repair": {"status": "PERHAPS", "lists": None}},
    lambda s: {**s, "repair": {**s["repair"], "lists": {"human": ["nope"], "cobot": []}}},
    lambda s: {**s, "repair": {**s["repair"], "lists": {"human": s["repair"]["lists"]["human"] * 2,
                                                        "cobot": s["repair"]["lists"]["cobot"]}}},
    lambda s: {**s, "repair": "lists"},
])
def test_a_damaged_repair_session_is_refused_with_words(disk, data):
    d = Dispatcher(disk, mode="repair")
    d.start()
    with pytest.raises(DispatchError, match="saved repair plan"):
        Dispatcher.resume(disk, data(copy.deepcopy(d.to_dict())))


@pytest.mark.parametrize("kwargs, words", [
    ({"mode": "mpc"}, "mode must be repair, rolling or None"),
    ({"mode": "REPAIR"}, "mode must be"),
    ({"mode": ["repair"]}, "mode must be"),
    ({"mode": "repair", "time_limit": 0}, "time_limit"),
    ({"mode": "repair", "time_limit": float("nan")}, "time_limit"),
    ({"mode": "repair", "time_limit": "10"}, "time_limit"),
])
def test_bad_modes_and_limits_are_refused(disk, kwargs, words):
    with pytest.raises(DispatchError, match=words):
        Dispatcher(disk, **kwargs)


def test_repair_plays_the_best_plan_found_when_nothing_is_proved_in_time(meter):
    d = Dispatcher(meter, mode="repair", time_limit=0.001)
    st = d.state()["repair"]
    assert st["status"] == "FEASIBLE" and "not proved optimal" in st["note"] and st["planned"] is not None
    d.start()
    finish_nominal(d)
    plan = d.to_plan()
    assert validate_plan(plan, meter) == [] and "optimal" in {a.decided_by for a in plan.attempts}


def test_repair_without_an_exact_model_falls_back_to_the_copilot_and_says_so(disk):
    d = Dispatcher(disk, settings=CellSettings(outcome_model="fuzzy"), mode="repair")
    st = d.state()
    assert st["method"] == "repair" and st["repair"]["status"] == "NONE" and st["repair"]["lists"] is None
    assert "copilot" in st["repair"]["note"] and "crisp" in st["repair"]["note"]
    d.start()
    finish_nominal(d)
    assert {a.decided_by for a in d.to_plan().attempts} == {"fuzzy"}
    again = Dispatcher.resume(disk, json.loads(json.dumps(d.to_dict())))
    assert again.state() == d.state()


def test_repair_bad_reports_change_nothing(disk):
    d = Dispatcher(disk, mode="repair")
    a = d.start()
    op = next(o for o, t in a.items() if t is not None)
    before = json.dumps(d.to_dict(), sort_keys=True), json.dumps(d.state(), sort_keys=True)
    for call in (lambda: d.report(op, a[op], "finished"), lambda: d.report(op, "no-such-task", "done"),
                 lambda: d.report("robot", a[op], "done"), lambda: d.start()):
        with pytest.raises(DispatchError):
            call()
        assert (json.dumps(d.to_dict(), sort_keys=True), json.dumps(d.state(), sort_keys=True)) == before


def test_infeasible_closes_a_cobot_task_and_is_refused_where_nobody_could_finish(disk):
    d = Dispatcher(disk, mode="repair")
    a = d.start()
    task = a["cobot"]
    assert task is not None and d.cell.completes[HUMAN][disk.index(task)]
    d.report("cobot", task, "infeasible", 1.0)
    assert d.ep.closed[COBOT] & (1 << disk.index(task)) and d.state()["log"][-1]["outcome"] == "infeasible"
    for _ in range(100):                                     # until the person has it
        if d.assignments()["human"] == task:
            break
        busy = [o for o, t in d.assignments().items() if t is not None]
        d.report(busy[0], d.assignments()[busy[0]], "done")
    assert d.assignments()["human"] == task
    before = json.dumps(d.to_dict(), sort_keys=True)
    with pytest.raises(DispatchError, match="nobody could finish"):
        d.report("human", task, "infeasible")
    assert json.dumps(d.to_dict(), sort_keys=True) == before


def test_the_cobot_may_not_give_up_a_task_the_person_cannot_do():
    from hrc_core import generate_product
    product = generate_product(12, 1)
    d = Dispatcher(product, mode="repair")
    d.start()
    only_cobot = {product.ids[i] for i in range(product.n) if not d.cell.completes[HUMAN][i]}
    assert only_cobot, "the generated product has no task only the cobot can complete"
    for _ in range(100):
        task = d.assignments()["cobot"]
        if task in only_cobot:
            break
        end, op = min((a.end, op) for op, a in enumerate(d.ep.current) if a is not None)
        d.report(("human", "cobot")[op], d.cell.task_id(d.ep.current[op].task), "done", end)
    assert task in only_cobot
    before = json.dumps(d.to_dict(), sort_keys=True)
    with pytest.raises(DispatchError, match="person cannot complete it either"):
        d.report("cobot", task, "infeasible")
    assert json.dumps(d.to_dict(), sort_keys=True) == before
    d.report("cobot", task, "failed")                        # a failure leaves it open to the cobot, which tries again
    assert not d.ep.closed[COBOT] & (1 << product.index(task))


def test_random_floor_reports_always_end_in_a_valid_resumable_run(meter):
    """Overrides, failures and infeasible reports at random: every run ends, validates and resumes the same."""
    import random
    from hrc_core.dashboard.live import override_options
    saved = Dispatcher(meter, mode="repair").to_dict()
    for seed in range(6):
        rng = random.Random(seed)
        d = Dispatcher.resume(meter, copy.deepcopy(saved))
        d.start()
        t = 0.0
        for _ in range(600):
            if d.finished:
                break
            t += rng.choice([0.5, 1, 2])
            if rng.random() < 0.1:
                op = rng.choice(["human", "cobot"])
                if override_options(d, op):
                    d.override(op, rng.choice(override_options(d, op)), max(t, d.ep.time))
                    continue
            busy = [o for o, x in d.assignments().items() if x is not None]
            assert busy, f"seed {seed}: nobody works and the run is not finished"
            op = rng.choice(busy)
            a = d.ep.current[("human", "cobot").index(op)]
            at = max(t, a.start + 0.5, d.ep.time)
            try:
                d.report(op, d.assignments()[op], rng.choice(["done", "done", "done", "failed", "infeasible"]), at)
            except DispatchError:
                d.report(op, d.assignments()[op], "done", at)
        assert d.finished, f"seed {seed}"
        assert validate_plan(d.to_plan(), meter) == []
        assert Dispatcher.resume(meter, json.loads(json.dumps(d.to_dict()))).state() == d.state()


# ---------------------------------------------------------------- cobot stops (SPEC §3.3)
def test_a_cobot_stop_interrupts_its_task_and_a_restart_brings_it_back(meter):
    d = Dispatcher(meter)
    first = d.start()
    task = first["cobot"]
    assert task is not None
    after = d.stop(0.5)
    assert after["cobot"] is None and d.state()["cobot_stopped"]
    cut = d.state()["log"][-1]
    assert cut["outcome"] == "interrupted" and cut["task"] == task and cut["end"] == 0.5 and cut["reward"] == 0
    with pytest.raises(DispatchError, match="already stopped"):
        d.stop(0.6)
    with pytest.raises(DispatchError, match="stopped"):
        d.override("cobot", task, 0.7)
    d.report("human", after["human"], "done")
    back = d.restart(4.0)
    assert not d.state()["cobot_stopped"] and back["cobot"] is not None
    with pytest.raises(DispatchError, match="not stopped"):
        d.restart(5.0)
    while not d.finished:
        a = d.assignments()
        op = "human" if a["human"] else "cobot"
        d.report(op, a[op], "done")
    plan = d.to_plan()
    assert plan.extra["stops"] == [[0.5, 4.0]] and validate_plan(plan, meter) == []
    again = Dispatcher.resume(meter, d.to_dict())
    assert again.to_plan().to_dict() == plan.to_dict()


def test_a_stop_before_the_run_starts_is_refused(meter):
    with pytest.raises(DispatchError, match="not started"):
        Dispatcher(meter).stop(0.0)


# ---------------------------------------------------------------- rolling between events (SPEC §3.2)
def _finish(d, bump=0.0):
    while not d.finished:
        a = d.assignments()
        cur = [(op, d.ep.current[0 if op == "human" else 1]) for op in ("human", "cobot") if a[op]]
        op, att = min(cur, key=lambda x: x[1].end)
        d.report(op, a[op], "done", max(d.ep.time, att.end + bump))


class GatedPlanner(RollingPlanner):
    """A re-solve that waits until its gate file exists (it runs in the dispatcher's worker process)."""

    gate = ""

    def schedule(self, ep, hint=None):
        import os
        import time as _time
        deadline = _time.time() + 60
        while not os.path.exists(self.gate) and _time.time() < deadline:
            _time.sleep(0.02)
        return super().schedule(ep, hint)


def test_rolling_answers_while_its_re_solve_is_still_running(meter, tmp_path):
    """The re-solve runs apart from the answer (a process of its own): a report returns while the
    solver has not finished (here held until the test lets it go), and the plan it then finds is
    taken at the next event only if it scores more; a replay takes it at the same point without
    solving."""
    d = Dispatcher(meter, mode="rolling", rolling_budget=0.05)
    gated = GatedPlanner(d.rolling.planner.cell, 0.05)
    gated.gate = str(tmp_path / "go")
    d.rolling.planner = gated
    a = d.start()
    op = "human" if a["human"] else "cobot"
    d.report(op, a[op], "done", d.ep.current[0 if op == "human" else 1].end + 2)    # late: off the forecast
    assert d._resolve is not None and not d._resolve.done()      # answered, the solver still at work
    (tmp_path / "go").write_text("")
    assert d.wait_for_resolve(60)
    _finish(d, bump=1.0)
    assert d.rolling.solves >= 1 and validate_plan(d.to_plan(), meter) == []
    again = Dispatcher.resume(meter, d.to_dict())
    assert again.to_plan().to_dict() == d.to_plan().to_dict()
    assert sum("replan" in e for e in d.events) == again.rolling.switches


def test_rolling_takes_a_better_plan_found_between_events_and_records_it(meter, monkeypatch):
    d = Dispatcher(meter, mode="rolling", rolling_budget=0.05)
    monkeypatch.setattr(d.rolling, "adopt", lambda ep, cand: (d.rolling.incumbent.lists.update(
        {HUMAN: list(d.rolling.incumbent.lists[HUMAN])}), True)[1])
    a = d.start()
    op = "human" if a["human"] else "cobot"
    d.report(op, a[op], "done", d.ep.current[0 if op == "human" else 1].end + 2)
    assert d.wait_for_resolve(60)
    a = d.assignments()
    op = "human" if a["human"] else "cobot"
    d.report(op, a[op], "done")
    assert "replan" in d.events[-1] and set(d.events[-1]["replan"]) == {"human", "cobot"}


# ---------------------------------------------------------------- resuming exactly (kill -9 recovery, SPEC §9)
class _Worker:
    """Stands in for the re-solve process (``dispatch._resolver``): a job answers at once or at a
    later event as ``rng`` picks (``rng`` None: always at once), with ``answer`` (default: the real
    re-solve), as a worker that runs between events would."""

    def __init__(self, rng=None, answer=None):
        self.rng, self.answer, self.pending = rng, answer, []

    def submit(self, fn, *args):
        future = Future()
        self.pending.append((future, fn, args))
        self.tick()
        return future

    def tick(self):
        keep = []
        for future, fn, args in self.pending:
            if self.rng is None or self.rng.random() < 0.5:
                future.set_result(self.answer(*args) if self.answer and args else fn(*args))
            else:
                keep.append((future, fn, args))
        self.pending = keep


def _lists(d: Dispatcher):
    """The plan a replay must have rebuilt too: repair's lists, or rolling's incumbent (lists, hand-outs)."""
    if d.repair is not None:
        return copy.deepcopy(d.repair.lists)
    if d.rolling is not None and getattr(d.rolling, "_episode", None) is not None:
        return copy.deepcopy(d.rolling.incumbent.lists), list(d.rolling.incumbent._given)
    return None


def _assert_resumes_the_same(product, d: Dispatcher, where: str, lists: bool = True) -> Dispatcher:
    """The stored events (through JSON) resume to ``d``'s assignments and state, and its lists (``lists``)."""
    again = Dispatcher.resume(product, json.loads(json.dumps(d.to_dict())))
    assert again.assignments() == d.assignments(), where
    assert again.state() == d.state(), where
    assert not lists or _lists(again) == _lists(d), where
    return again


def test_a_rolling_session_resumes_the_same_whenever_its_re_solves_answered(disk, monkeypatch):
    """A re-solve started after an event used to bring the incumbent's lists up to date then (live
    only): the task just handed out was forgotten, so one the person was then moved off (an override)
    did not go back to its list, while a replay, which starts no re-solve, put it back; the live cell
    and its resumed copy then disagreed on the next assignment, and a later report of the live one
    could not be replayed ("task 2 is not assigned to the human"). Here every re-solve answers at once
    with nothing found; the displaced task goes back to the front of the person's list, live or resumed."""
    from hrc_core import dispatch
    monkeypatch.setattr(dispatch, "_resolver", lambda: _Worker(answer=lambda *args: None))
    plan = {"status": "FEASIBLE", "note": "a given order", "solve_seconds": 0.0,
            "lists": {"human": ["15", "14", "13", "7", "8", "2", "12", "11", "4"],
                      "cobot": ["3", "5", "1", "10", "9", "6"]}}
    d = Dispatcher(disk, mode="rolling", repair_plan=plan)
    steps = [("start",), ("report", "human", "13", "done", 6.0), ("report", "human", "4", "done", 8.0),
             ("override", "human", "2", None), ("report", "human", "2", "done", 9.0),
             ("override", "human", "9", None), ("report", "human", "9", "done", 10.0)]
    for name, *args in steps:
        getattr(d, name)(*args)
        _assert_resumes_the_same(disk, d, f"after {name} {args}", lists=False)     # what the floor sees
    assert d.assignments()["human"] == "12"     # moved off 12 for 9, the person has 12 back
    _finish(d)
    assert validate_plan(d.to_plan(), disk) == []
    _assert_resumes_the_same(disk, d, "at the end")


def _another_plan(seed: int):
    """A re-solve's answer without the solver (fast): the lists it was given with every task left in
    one, and the best of a few random moves of a task played out from the state (``adopt`` takes it
    only when it scores more), or, now and then, nothing found."""
    import random
    from hrc_core.policies import playout
    rng = random.Random(seed)

    def answer(planner, snap, lists):
        if rng.random() < 0.2:
            return None
        left = ((1 << snap.cell.n) - 1) & ~snap.removed & ~snap.busy
        best = {op: [i for i in v if left >> i & 1] for op, v in lists.items()}
        best[HUMAN] += [i for i in range(snap.cell.n) if left >> i & 1 and all(i not in v for v in best.values())]
        value = playout(planner.cell, snap, best)[0]
        for _ in range(6):
            cand = {op: list(v) for op, v in best.items()}
            src = rng.choice([op for op, v in cand.items() if v] or [HUMAN])
            if cand[src]:
                task = cand[src].pop(rng.randrange(len(cand[src])))
                to = rng.choice([HUMAN, COBOT])
                cand[to].insert(rng.randrange(len(cand[to]) + 1), task)
            if (v := playout(planner.cell, snap, cand)[0]) > value:
                best, value = cand, v
        return best
    return answer


def _random_event(d: Dispatcher, rng, t: float) -> bool:
    """One event the floor could send (a report, an override, a stop or restart); False if refused."""
    from hrc_core.dashboard.live import override_options
    r = rng.random()
    try:
        if r < 0.1 or (d.ep.down and not any(d.assignments().values())):
            (d.restart if d.ep.down else d.stop)(t)
        elif r < 0.35:
            op = rng.choice(["human", "cobot"])
            if not override_options(d, op):
                return False
            d.override(op, rng.choice(override_options(d, op)), rng.choice([None, t]))
        else:
            op = rng.choice([o for o, x in d.assignments().items() if x is not None])
            a = d.ep.current[("human", "cobot").index(op)]
            at = rng.choice([None, max(t, a.start)])
            try:
                d.report(op, d.assignments()[op], rng.choice(["done", "done", "failed", "infeasible"]), at)
            except DispatchError:
                d.report(op, d.assignments()[op], "done", at)
    except DispatchError:
        return False
    return True


@pytest.mark.parametrize("mode", ["rolling", "repair", None])
def test_random_live_sessions_resume_to_the_same_state_after_every_event(disk, meter, mode, monkeypatch):
    """Property: reports, overrides, stops and restarts at random, from random starting plans, the
    re-solves answering at random moments; after every event the stored events resume to the same
    assignments, state, log and lists, and the cell carries on from the resumed copy now and then
    (a killed service back from its store)."""
    import random
    from hrc_core import dispatch
    adopted = False
    for seed in range(3):
        rng = random.Random(seed)
        product = (disk, meter)[seed % 2]
        monkeypatch.setattr(dispatch, "_resolver", lambda w=_Worker(random.Random(seed), _another_plan(seed)): w)
        ids = list(product.ids)
        rng.shuffle(ids)
        cut = rng.randrange(1, len(ids))
        plan = {"status": "FEASIBLE", "note": "random", "solve_seconds": 0.0,
                "lists": {"human": ids[:cut], "cobot": ids[cut:]}}
        d = Dispatcher(product, mode=mode, repair_plan=plan if mode else None, rolling_budget=0.01)
        d.start()
        t = 0.0
        for k in range(25):
            if d.finished:
                break
            dispatch._resolver().tick()
            t = max(t, d.ep.time) + rng.choice([0, 0.5, 1, 3])
            if _random_event(d, rng, t):
                again = _assert_resumes_the_same(product, d, f"{product.name} {mode} seed {seed} event {k}")
                adopted = adopted or any("replan" in e for e in d.events)
                d = again if rng.random() < 0.15 else d
    assert adopted or mode != "rolling"         # better plans were taken between events, and replayed
