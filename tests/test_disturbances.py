"""The disturbances of a real cell (SPEC §3.3): in the simulator, the plan and its validator, the
presets (hrc_core/disturbances.py), the command line, and the policies that must live with them."""
import json
import math

import pytest

import hrc_core
from hrc_core.cell import COBOT, HUMAN, Cell
from hrc_core.cli import main
from hrc_core.disturbances import REALISTIC, apply_preset, mean_task_time
from hrc_core.plan import Plan, episode_plan, validate_plan
from hrc_core.policies import GreedyPolicy, LookaheadPolicy, RollingPolicy, make_policy
from hrc_core.product import CLASS_NAMES
from hrc_core.settings import CellSettings

METER = "data/electric_meter.csv"
LAPTOP = "tests/fixtures/laptop_seconds.csv"


@pytest.fixture(scope="module")
def meter():
    return hrc_core.load_product(METER)


@pytest.fixture(scope="module")
def laptop():
    return hrc_core.load_product(LAPTOP)


def _trace(ep):
    return [(a.task, a.operator, a.start, a.end, a.outcome, a.decided_by, a.difficulty_class) for a in ep.attempts]


# ---------------------------------------------------------------- settings
@pytest.mark.parametrize("kw, word", [({"deviation": 1.5}, "deviation"), ({"condition": -0.1}, "condition"),
                                      ({"cobot_mtbf": 5.0}, "cobot_mttr"), ({"cobot_mttr": 2.0}, "cobot_mtbf"),
                                      ({"cobot_mtbf": -1.0, "cobot_mttr": 1.0}, "mtbf"),
                                      ({"deviation": True}, "deviation")])
def test_bad_disturbance_settings_are_refused_by_name(kw, word):
    with pytest.raises(ValueError, match=word):
        CellSettings(**kw)


def test_disturbances_make_a_cell_uncertain_and_its_nominal_settings_drop_them():
    s = CellSettings(deviation=0.1, cobot_mtbf=10, cobot_mttr=1, condition=0.2)
    assert s.uncertain and s.disturbed and not s.nominal().uncertain
    assert CellSettings.from_dict(s.to_dict()) == s
    assert not CellSettings().disturbed


# ---------------------------------------------------------------- the simulator
def test_same_seed_same_disturbed_episode_and_another_seed_another(meter):
    cell = Cell(meter, apply_preset(CellSettings(), meter, "realistic"))
    a, b = cell.run(GreedyPolicy(), seed=5), cell.run(GreedyPolicy(), seed=5)
    assert _trace(a) == _trace(b) and a.stops == b.stops
    assert _trace(cell.run(GreedyPolicy(), seed=6)) != _trace(a)


def test_disturbances_off_leave_the_episode_of_today(meter):
    """Each disturbance draws from its own generator: off, an episode is the one without them."""
    plain = Cell(meter, CellSettings(variable_times=True, failures=True))
    zero = Cell(meter, CellSettings(variable_times=True, failures=True, deviation=0.0, condition=0.0))
    assert _trace(plain.run(GreedyPolicy(), seed=3)) == _trace(zero.run(GreedyPolicy(), seed=3))


def test_deviation_the_person_starts_another_open_task(meter):
    cell = Cell(meter, CellSettings(deviation=1.0))
    ep = cell.run(GreedyPolicy(), seed=1)
    person = [a for a in ep.attempts if a.operator == HUMAN]
    assert ep.deviations > 0 and sum(a.decided_by == "person" for a in person) == ep.deviations
    # with deviation 1 the person never takes greedy's choice where another task was open
    assert all(a.decided_by in ("person", "greedy") for a in person)
    assert ep.done
    assert not any(a.decided_by == "person" for a in Cell(meter).run(GreedyPolicy(), seed=1).attempts)


def test_cobot_stops_interrupt_its_task_which_goes_back_to_the_pool(meter):
    cell = Cell(meter, CellSettings(cobot_mtbf=3.0, cobot_mttr=1.0))
    ep = cell.run(GreedyPolicy(), seed=2)
    cut = [a for a in ep.attempts if a.outcome == "interrupted"]
    assert ep.stops and cut and ep.done
    starts = [s for s, _ in ep.stops]
    for a in cut:
        assert a.operator == COBOT and a.reward == 0 and not a.completed
        assert any(math.isclose(a.end, s) for s in starts)
        assert any(b.task == a.task and b.completed for b in ep.attempts)     # done later, by someone
    for a in ep.attempts:
        if a.operator == COBOT:
            assert not any(s < a.end and a.start < e for s, e in ep.stops if a.outcome != "interrupted")


def test_condition_makes_components_harder_from_their_first_attempt(meter):
    cell = Cell(meter, CellSettings(condition=1.0))
    ep = cell.run(GreedyPolicy(), seed=0)
    raisable = cell.raisable
    assert raisable and ep.raised == raisable
    for a in ep.attempts:
        raised = bool(raisable >> a.task & 1)
        assert a.difficulty_class == CLASS_NAMES[(cell.raised if raised else cell).difficulty_class[a.task]]
        assert raised == (a.difficulty_class != CLASS_NAMES[cell.difficulty_class[a.task]])
        if a.completed:
            table = cell.raised if raised else cell
            assert math.isclose(a.end - a.start, table.nominal_duration(a.operator, a.task))
            assert math.isclose(a.quality, table.quality[a.operator][a.task])
    plain = Cell(meter).run(GreedyPolicy(), seed=0)
    assert ep.total_reward != plain.total_reward


def test_a_component_only_the_cobot_can_do_keeps_its_class(meter):
    cell = Cell(meter)
    for i in range(cell.n):
        if not cell.completes[HUMAN][i]:
            assert not cell.raisable >> i & 1


# ---------------------------------------------------------------- plans and the validator
@pytest.mark.parametrize("policy", ["greedy", "fuzzy", "random", "repair", "lookahead"])
def test_every_disturbed_episode_gives_a_valid_plan(meter, laptop, policy):
    for product in (meter, laptop):
        cell = Cell(product, apply_preset(CellSettings(), product, "realistic").replace(deviation=0.3))
        pol = make_policy(policy, cell)
        for seed in range(6):
            plan = Plan.from_json(episode_plan(cell.run(pol, seed=seed)).to_json())
            assert validate_plan(plan, product) == [], (product.name, policy, seed)


def _plan_with(meter, settings, want):
    cell = Cell(meter, settings)
    for seed in range(30):
        plan = episode_plan(cell.run(GreedyPolicy(), seed=seed))
        if want(plan):
            return plan
    raise AssertionError("no such episode in 30 seeds")


def test_the_validator_refuses_an_interrupted_attempt_without_a_stop(meter):
    plan = _plan_with(meter, CellSettings(cobot_mtbf=4.0, cobot_mttr=1.0),
                      lambda p: any(a.outcome == "interrupted" for a in p.attempts))
    assert validate_plan(plan, meter) == []
    moved = Plan.from_dict({**plan.to_dict(), "stops": [[s + 0.25, None if e is None else e + 0.25]
                                                          for s, e in plan.extra["stops"]]})
    assert any(p.column in ("end", "start") for p in validate_plan(moved, meter))
    gone = plan.to_dict()
    del gone["stops"]
    assert any(p.column == "stops" for p in validate_plan(Plan.from_dict(gone), meter))
    no_stops = plan.to_dict()
    no_stops["settings"] = {**no_stops["settings"], "disturbances": {}}
    assert validate_plan(Plan.from_dict(no_stops), meter)


def test_the_validator_checks_the_revealed_classes(meter):
    plan = _plan_with(meter, CellSettings(condition=0.5), lambda p: any(
        a.difficulty_class and a.difficulty_class != "Low" for a in p.attempts))
    assert validate_plan(plan, meter) == [] and "difficulty_class" in json.dumps(plan.to_dict())
    d = plan.to_dict()
    cell = Cell(meter)
    k = next(k for k, a in enumerate(d["attempts"]) if a["difficulty_class"] == "Low"
             and cell.raisable >> meter.index(a["task"]) & 1)
    d["attempts"][k]["difficulty_class"] = "High"
    assert any(p.column == "difficulty_class" for p in validate_plan(Plan.from_dict(d), meter))


# ---------------------------------------------------------------- presets and the command line
def test_the_realistic_preset_scales_the_stops_with_the_products_task_time(meter, laptop):
    for product in (meter, laptop):
        s = apply_preset(CellSettings(), product, "realistic")
        tau = mean_task_time(product, CellSettings())
        assert s.variable_times and s.failures and s.deviation == REALISTIC.deviation
        assert math.isclose(s.cobot_mtbf, REALISTIC.mtbf_tasks * tau, rel_tol=1e-6)
        assert math.isclose(s.cobot_mttr, REALISTIC.mttr_tasks * tau, rel_tol=1e-6)
    assert mean_task_time(laptop, CellSettings()) > 10 * mean_task_time(meter, CellSettings())


def test_cli_disturbance_flags_reach_the_plan(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert main(["simulate", METER, "--out", str(out), "--policy", "greedy", "--disturbances", "realistic",
                 "--deviation", "0.5", "--seed", "3"]) == 0
    d = json.loads(out.read_text())
    assert d["settings"]["disturbances"]["deviation"] == 0.5 and d["settings"]["disturbances"]["cobot_mtbf"] > 0
    assert d["settings"]["variable_times"] and "deviations" in d["kpis"]
    assert main(["validate", METER]) == 0
    assert main(["simulate", METER, "--out", str(out), "--condition", "2"]) == 2
    assert "condition" in capsys.readouterr().err


def test_cli_evaluate_counts_the_disturbances_per_episode(tmp_path):
    out = tmp_path / "s.json"
    assert main(["evaluate", METER, "--out", str(out), "--policy", "greedy", "--episodes", "5",
                 "--cobot-mtbf", "5", "--cobot-mttr", "1", "--deviation", "0.5"]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert sum(r["interrupted"] for r in rows) > 0 and sum(r["deviations"] for r in rows) > 0


# ---------------------------------------------------------------- the policies
def test_repair_gives_back_a_task_the_person_did_not_take(meter):
    """With the person choosing for themselves half the time, repair's lists must not lose the task
    handed out and not started (before: the cell stalled, CellStuck)."""
    cell = Cell(meter, CellSettings(deviation=0.5))
    pol = make_policy("repair", cell)
    for seed in range(8):
        assert cell.run(pol, seed=seed).done


def test_rolling_and_lookahead_play_the_plan_itself_on_a_deterministic_cell(laptop):
    """Nothing leaves the forecast: rolling never re-solves and plays repair's episode; lookahead
    ends no lower than repair (it plays each alternative out on this very model)."""
    cell = Cell(laptop)
    repair = cell.run(make_policy("repair", cell), seed=0)
    rolling = RollingPolicy(cell)
    ep = cell.run(rolling, seed=0)
    assert rolling.solves == 0 and _trace(ep) == [t[:5] + ("optimal", None) for t in _trace(repair)]
    assert cell.run(LookaheadPolicy(cell), seed=0).total_reward >= repair.total_reward - 1e-9


def test_rolling_replaces_its_plan_only_with_a_better_one(meter):
    """Every plan rolling takes scores more, played out from that moment on the nominal model, than
    the plan it replaced; the episode under realistic disturbances stays valid."""
    cell = Cell(meter, apply_preset(CellSettings(), meter, "realistic"))
    rolling = RollingPolicy(cell, time_limit=0.05)
    switches = []
    adopt = rolling.adopt

    def spy(ep, cand):
        before = rolling._playout(ep, rolling.lists_now(ep))[0]
        took = adopt(ep, cand)
        if took:
            switches.append((before, rolling._playout(ep, rolling.incumbent.lists)[0]))
        return took
    rolling.adopt = spy
    for seed in range(8):                        # until a re-solve has beaten the plan being played
        ep = cell.run(rolling, seed=seed)
        assert ep.done and validate_plan(episode_plan(ep), meter) == []
        if switches:
            break
    assert switches and all(after > before for before, after in switches)
