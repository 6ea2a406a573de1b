"""The exact planner (issue 4): against a brute force over every plan the simulator allows,
on tiny products; validity of every plan; the settings it refuses; the time limit."""
from __future__ import annotations

from functools import lru_cache

import pytest
from hypothesis import HealthCheck, given, settings as hsettings, strategies as st

from conftest import DATA, csv_bytes, mini_rows, set_cell
from hrc_core.cell import COBOT, HUMAN, INF, Cell
from hrc_core.exact import ExactResult, optimal_lists, solve
from hrc_core.generate import generate_product
from hrc_core.plan import validate_plan
from hrc_core.policies import make_policy
from hrc_core.product import bits, load_product, parse_product
from hrc_core.rewards import Alphas, PillarWeights
from hrc_core.settings import CellSettings

TOL = 1e-6
BOUND_SLACK = 1e-6


# ---------------------------------------------------------------- the brute force
def brute_force(cell: Cell, infeasible: bool = False) -> tuple[float, float]:
    """(best episode reward, least makespan among the plans of that reward) over every plan.

    A depth-first search over the simulator's own states: at t = 0 and after every finish
    (ties: the person's first), each free operator either starts any task open to it or
    waits for the next event; the cobot only in collaborative mode (some open task a
    starter, ``cell.cobot_starter``, judged before either starts at that instant); rewards and
    tool changes come from ``Episode.resolve``, the cycle's cost from ``Cell.cycle_cost``.
    Any valid plan can be shifted left until each start is at 0 or at a finish without
    changing any operator's order, hence its reward, and without raising its makespan, so
    this covers every plan. With ``infeasible`` the search also tries attempts that do not
    complete (they only cost; slow beyond 6 components).
    """
    full = (1 << cell.n) - 1
    per_time = cell.cycle_cost(1.0)

    def episode(t, removed, cur, closed, last_tool):
        ep = cell.episode()
        ep.time = t
        for i in bits(removed):
            ep.elig.remove(i)
        for att in cur:
            if att is not None:
                ep.begin(att)
        ep.closed = list(closed)
        ep.last_tool = last_tool
        return ep

    @lru_cache(maxsize=None)
    def best(t, removed, cur, closed, last_tool):
        if removed == full:
            return -per_time * t, t
        ep = episode(t, removed, cur, closed, last_tool)
        options = {}
        for op in (HUMAN, COBOT):
            options[op] = [None]
            if cur[op] is None:
                options[op] += [i for i in bits(ep.open_mask(op)) if infeasible or cell.completes[op][i]]
        result = None
        for a in options[HUMAN]:
            collaborative = bool(ep.open_mask(COBOT) & cell.cobot_starter)   # judged before either starts
            for b in options[COBOT]:
                if a is not None and a == b:
                    continue
                if b is not None and not collaborative:
                    continue
                new, gain = list(cur), 0.0
                for op, i in ((HUMAN, a), (COBOT, b)):
                    if i is None:
                        continue
                    done = bool(cell.completes[op][i])
                    att = ep.resolve(op, i, done, "done" if done else "infeasible", t,
                                     t + cell.scale[op][i] * cell.units[op][i], "optimal")
                    new[op] = att
                    gain += att.reward
                if new[HUMAN] is None and new[COBOT] is None:
                    continue
                ends = [new[op].end if new[op] is not None else INF for op in (HUMAN, COBOT)]
                op = HUMAN if ends[HUMAN] <= ends[COBOT] else COBOT
                att, new[op] = new[op], None
                rem, cl, lt = removed, list(closed), last_tool
                if att.completed:
                    rem |= 1 << att.task
                    if op == HUMAN:
                        lt = cell.tool[att.task]
                else:
                    cl[op] |= 1 << att.task
                sub = best(att.end, rem, tuple(new), tuple(cl), lt)
                if sub is None:
                    continue
                cand = (gain + sub[0], sub[1])
                if (result is None or cand[0] > result[0] + TOL
                        or (abs(cand[0] - result[0]) <= TOL and cand[1] < result[1])):
                    result = cand
        return result

    return best(0.0, 0, (None, None), (0, 0), None)


def check(result: ExactResult, cell: Cell):
    """Everything a returned result must satisfy."""
    assert result.status in ("OPTIMAL", "FEASIBLE")
    assert validate_plan(result.plan, cell.product) == []
    assert result.plan.settings["policy"] == "optimal"
    assert "time_limit" in result.plan.settings
    assert all(a.decided_by == "optimal" and a.completed for a in result.attempts)
    assert sorted(a.task for a in result.attempts) == list(range(cell.n))
    cost = cell.cycle_cost(result.makespan)
    assert result.reward == pytest.approx(sum(a.reward for a in result.attempts) - cost, abs=TOL)
    assert result.reward == pytest.approx(result.plan.kpis["episode_reward"], abs=TOL)
    assert result.makespan == pytest.approx(result.plan.kpis["makespan"])
    assert result.bound >= result.reward - TOL
    assert result.gap >= 0


def assert_matches(cell: Cell, infeasible: bool = False):
    reward, makespan = brute_force(cell, infeasible)
    result = solve(cell, time_limit=10)
    check(result, cell)
    assert result.status == "OPTIMAL"
    assert result.reward == pytest.approx(reward, rel=TOL, abs=TOL)
    # the bound carries the rewards' integer rounding (docs/exact.md), at most ~1e-6 per task,
    # and that of the cycle's cost per time step over the horizon
    slack = result.stats["rounding_slack"]
    assert result.bound == pytest.approx(reward, rel=TOL, abs=BOUND_SLACK * max(1, cell.n) + 2 * slack)
    assert result.makespan == pytest.approx(makespan, rel=TOL)
    assert result.makespan_bound == pytest.approx(makespan, rel=TOL)
    return result, reward


# ---------------------------------------------------------------- against the brute force
ECONOMIC = PillarWeights(economic=100, social=0, environmental=50)   # tool changes cost ~50


@pytest.mark.parametrize("n", range(1, 9))
@pytest.mark.parametrize("seed", [0, 1])
def test_matches_brute_force_on_generated_products(n, seed):
    assert_matches(Cell(generate_product(n, seed)), infeasible=n <= 4)


@pytest.mark.parametrize("n", [5, 7, 8])
@pytest.mark.parametrize("seed", [2, 3])
@pytest.mark.parametrize("weights,skill", [(ECONOMIC, "medium"), (PillarWeights(70, 40, 20), "high"),
                                           (PillarWeights(), "acceptable")])
def test_matches_brute_force_with_other_weights_and_skills(n, seed, weights, skill):
    """α from unequal weights are not round numbers: the rewards are rounded at 1e-6 inside."""
    assert_matches(Cell(generate_product(n, seed), CellSettings(weights=weights, skill=skill)))


@pytest.mark.parametrize("n", [3, 5, 7, 8])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_brute_force_with_explicit_precedence(n, seed):
    product = generate_product(n, seed, precedence=True)
    assert product.uses_precedence
    assert_matches(Cell(product), infeasible=n <= 3)


@pytest.mark.parametrize("n", [3, 6, 8])
@pytest.mark.parametrize("seed", [0, 1])
def test_matches_brute_force_with_nominal_times(n, seed):
    product = generate_product(n, seed, nominal_times=True)
    assert product.has_nominal_times
    assert_matches(Cell(product))


@pytest.mark.parametrize("seed", range(4))
def test_matches_brute_force_on_dense_graphs_and_two_tools(seed):
    assert_matches(Cell(generate_product(9, seed, extra_edges=0.6, tools=2)))
    assert_matches(Cell(generate_product(9, seed + 10, tools=4), CellSettings(weights=ECONOMIC)))


@pytest.mark.parametrize("n", [9, 10, 11])
@pytest.mark.parametrize("seed", [4, 5, 6])
def test_matches_brute_force_on_larger_tiny_products(n, seed):
    options = [{}, {"precedence": True}, {"nominal_times": True}][seed % 3]
    assert_matches(Cell(generate_product(n, seed, **options)))


@hsettings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 7), seed=st.integers(0, 10_000), skill=st.sampled_from(["acceptable", "medium", "high"]),
       economic=st.sampled_from([0, 50, 100]), social=st.sampled_from([0, 50, 100]),
       precedence=st.booleans(), nominal_times=st.booleans())
def test_matches_brute_force_property(n, seed, skill, economic, social, precedence, nominal_times):
    product = generate_product(n, seed, precedence=precedence, nominal_times=nominal_times)
    weights = PillarWeights(economic=economic, social=social, environmental=50)
    assert_matches(Cell(product, CellSettings(weights=weights, skill=skill)))


@pytest.mark.parametrize("n", [4, 6, 8])
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("change", [{"objective": "thesis"}, {"cycle_weight": 5.0}, {"cycle_weight": 0.25}])
def test_matches_brute_force_on_either_objective(n, seed, change):
    assert_matches(Cell(generate_product(n, seed), CellSettings(**change)))


def test_the_cycle_objective_trades_reward_for_makespan():
    """With a costly clock the optimum is a shorter plan than the thesis's optimum, and each
    objective's optimum is at least as good as the other's plan scored on it."""
    from hrc_core.plan import compute_kpis
    product = generate_product(10, 3)
    thesis, cycle = (Cell(product, CellSettings(**c)) for c in ({"objective": "thesis"}, {"cycle_weight": 5.0}))
    rt, rc = solve(thesis, time_limit=10), solve(cycle, time_limit=10)
    assert rc.makespan < rt.makespan
    assert rc.reward >= compute_kpis(product, rt.plan.attempts, cycle.settings)["episode_reward"] - TOL
    assert rt.reward >= compute_kpis(product, rc.plan.attempts, thesis.settings)["episode_reward"] - TOL


def test_without_a_tool_cost():
    cell = Cell(generate_product(8, 3), CellSettings(alphas_override=Alphas(tool=0.0)))
    assert_matches(cell)


def test_the_brute_force_has_something_to_find():
    """The comparisons above would pass for a planner that copied the greedy policy if greedy
    were optimal: it is not, on most of these products."""
    better = 0
    for seed in range(6):
        cell = Cell(generate_product(8, seed))
        greedy = cell.run(make_policy("greedy", cell)).total_reward
        better += brute_force(cell)[0] > greedy + TOL
    assert better >= 3


# ---------------------------------------------------------------- hand-built products
def chain_rows():
    """1 (origin, tool A) - 2 (B) - 3 (A) - 4 (A): one component per level."""
    rows = mini_rows()
    set_cell(rows, "1", "connections", "2")
    set_cell(rows, "2", "connections", "1;3")
    set_cell(rows, "3", "connections", "2;4")
    set_cell(rows, "4", "connections", "3")
    for rid, tool in (("1", "A"), ("2", "B"), ("3", "A"), ("4", "A")):
        set_cell(rows, rid, "tool", tool)
    return rows


def test_mini_product_and_chain():
    assert_matches(Cell(parse_product(csv_bytes(mini_rows()))), infeasible=True)
    assert_matches(Cell(parse_product(csv_bytes(chain_rows()))), infeasible=True)


def test_taking_the_origin_early_saves_a_tool_change():
    """Origin 1 (A) holds 2 (B) and 3 (A); 4 (A) sits on 3. On levels alone the person's tools
    go A(4) A(3) B(2) A(1) or A A A B only if the origin comes off while 2 is still on
    (it may: it is one level below the top and touches the removed 3). Best: one change."""
    rows = mini_rows()
    set_cell(rows, "1", "connections", "2;3")
    set_cell(rows, "2", "connections", "1")
    set_cell(rows, "3", "connections", "1;4")
    set_cell(rows, "4", "connections", "3")
    for rid, tool in (("1", "A"), ("2", "B"), ("3", "A"), ("4", "A")):
        set_cell(rows, rid, "tool", tool)
        set_cell(rows, rid, "cobot_feasibility", "0")      # the person does everything
    cell = Cell(parse_product(csv_bytes(rows)))
    result, _ = assert_matches(cell, infeasible=True)
    assert result.plan.kpis["tool_changes"] == 1
    person = [cell.task_id(i) for i in optimal_lists(result)[HUMAN]]
    assert person.index("1") < person.index("2")


def test_a_phase_without_person_tasks_passes_the_tool_on():
    """1 (origin, B) holds 2 (B, person only) and 3 (cobot only), 3 holds 4 (cobot only), 4 holds
    5 (A, person only). No person task can fall in phase 3, so the person's tools are A, then B B:
    one change, which the count through the empty phase must not turn into none."""
    rows = mini_rows()[:1] + [list(r) for r in mini_rows()[1:4]] + [list(mini_rows()[1])]
    rows[4][0], rows[4][1] = "5", "part 5"
    spec = {"1": ("B", "10", "0", "2;3"), "2": ("B", "10", "0", "1"), "3": ("A", "0", "10", "1;4"),
            "4": ("A", "0", "10", "3;5"), "5": ("A", "10", "0", "4")}
    for rid, (tool, human, cobot, conn) in spec.items():
        set_cell(rows, rid, "tool", tool)
        set_cell(rows, rid, "human_feasibility", human)
        set_cell(rows, rid, "cobot_feasibility", cobot)
        set_cell(rows, rid, "connections", conn)
    product = parse_product(csv_bytes(rows))
    assert product.levels == (1, 2, 2, 3, 4)
    cell = Cell(product)
    result, _ = assert_matches(cell, infeasible=True)
    assert result.plan.kpis["tool_changes"] == 1


def test_a_product_the_person_cannot_touch():
    rows = mini_rows()
    for rid in ("1", "2", "3", "4"):
        set_cell(rows, rid, "human_feasibility", "0")
        set_cell(rows, rid, "cobot_feasibility", "10")
    cell = Cell(parse_product(csv_bytes(rows)))
    result, _ = assert_matches(cell)
    assert optimal_lists(result)[HUMAN] == []
    assert result.plan.kpis["tool_changes"] == 0


# ---------------------------------------------------------------- case studies, API, limits
@pytest.mark.parametrize("name", ["hard_disk_drive", "electric_meter"])
def test_case_studies_are_proven_optimal(name):
    cell = Cell(load_product(DATA / f"{name}.csv"))
    result = solve(cell, time_limit=20)
    check(result, cell)
    assert result.status == "OPTIMAL"
    assert result.gap == 0
    assert result.makespan_bound == pytest.approx(result.makespan)
    greedy = cell.run(make_policy("greedy", cell)).total_reward
    assert result.reward >= greedy - TOL
    assert result.wall_seconds < 20


def test_optimal_lists_are_the_operators_sequences():
    cell = Cell(generate_product(20, 4))
    result = solve(cell, time_limit=10)
    check(result, cell)
    lists = optimal_lists(result)
    assert set(lists) == {HUMAN, COBOT}
    assert sorted(lists[HUMAN] + lists[COBOT]) == list(range(cell.n))
    for op, tasks in lists.items():
        starts = [next(a.start for a in result.attempts if a.task == i) for i in tasks]
        assert starts == sorted(starts)
        assert all(next(a.operator for a in result.attempts if a.task == i) == op for i in tasks)


@pytest.mark.parametrize("change,words", [({"outcome_model": "fuzzy"}, "fuzzy"),
                                          ({"variable_times": True}, "variable times"),
                                          ({"failures": True}, "failures")])
def test_refuses_uncertain_settings(change, words):
    cell = Cell(generate_product(6, 0), CellSettings(**change))
    with pytest.raises(ValueError, match=words):
        solve(cell)


def test_refuses_a_negative_tool_cost():
    cell = Cell(generate_product(6, 0), CellSettings(alphas_override=Alphas(tool=-1.0)))
    with pytest.raises(ValueError, match="alpha_tool"):
        solve(cell)


@pytest.mark.parametrize("limit", [0.0, 0.02])
def test_a_tiny_time_limit_still_returns_a_valid_plan(limit):
    cell = Cell(load_product(DATA / "electric_meter.csv"))
    result = solve(cell, time_limit=limit)
    check(result, cell)
    assert result.wall_seconds < 3
    greedy = cell.run(make_policy("greedy", cell)).total_reward
    assert result.reward >= greedy - TOL


def test_one_worker_and_seeds():
    cell = Cell(generate_product(15, 7))
    a = solve(cell, time_limit=10, workers=1, seed=3)
    b = solve(cell, time_limit=10, workers=2, seed=0)
    for r in (a, b):
        check(r, cell)
        assert r.status == "OPTIMAL"
    assert a.reward == pytest.approx(b.reward)
    assert a.makespan == pytest.approx(b.makespan)
    assert a.plan.settings["workers"] == 1 and a.plan.settings["seed"] == 3


def test_a_warm_start_plan_is_never_lost_when_the_time_runs_out():
    """Issue 16: the exact planner never returns a plan worse than the best plan it was given."""
    from hrc_core import generate_product
    cell = Cell(generate_product(20, seed=0), CellSettings(skill="medium"))
    best = solve(cell, time_limit=20)
    cold = solve(cell, time_limit=0.001)
    assert cold.reward < best.reward                     # no time: the greedy plan, below the best
    warm = solve(cell, time_limit=0.001, warm_start=[best.attempts])
    assert warm.reward == pytest.approx(best.reward) and warm.status == "FEASIBLE"
    assert {a.decided_by for a in warm.plan.attempts} == {"optimal"}
    assert validate_plan(warm.plan, cell.product) == []
    unusable = [a._replace(completed=False) for a in best.attempts]   # not a whole plan: ignored
    assert solve(cell, time_limit=0.001, warm_start=[unusable]).reward == pytest.approx(cold.reward)


def test_the_size_estimates_count_the_literals_the_models_create():
    """The budget is checked on counts made without building the models: they must be the real ones."""
    from hrc_core import exact as X
    for product in (generate_product(40, seed=1), generate_product(30, seed=2, precedence=True),
                    load_product(DATA / "electric_meter.csv")):
        cell = Cell(product)
        P = X._Problem(cell)
        seq, _ = X._greedy_sequence(cell)
        for cap in (1, 3, X._runs_cap(P, X._scaled_reward(P, seq))):
            assert X._reward_model_size(P, cap) == len(X._RewardModel(P, cap).in_slot)
            H = sum(max(P.steps[op][i] for op in (HUMAN, COBOT) if P.completes[op][i]) for i in range(P.n))
            assert X._time_model_size(P, cap) == len(X._TimeModel(P, H, cap).in_window)


@pytest.mark.parametrize("objective", ["cycle", "thesis"])
def test_over_the_model_budget_the_best_known_plan_comes_back_with_a_valid_bound(objective):
    """Issue 16: above ``model_budget`` no model is built; the plan is the best known (greedy or a
    warm start), FEASIBLE, with a bound no lower than the proven optimum, and the note says why."""
    cell = Cell(generate_product(20, seed=0), CellSettings(skill="medium", objective=objective))
    best = solve(cell, time_limit=20)
    assert best.status == "OPTIMAL" and best.note == "" and best.stats["skipped"] == []
    greedy = cell.run(make_policy("greedy", cell)).total_reward
    cheap = solve(cell, time_limit=20, model_budget=1)
    assert cheap.status == "FEASIBLE" and cheap.stats["stage1_status"] == "SKIPPED"
    assert cheap.stats["stage2_status"] == "SKIPPED"
    assert "no proof in reach" in cheap.note and "reward model" in cheap.note
    assert cheap.reward == pytest.approx(greedy) and cheap.reward <= best.reward + TOL
    assert cheap.bound >= best.reward - TOL and cheap.gap > 0
    assert validate_plan(cheap.plan, cell.product) == []
    warm = solve(cell, time_limit=20, model_budget=1, warm_start=[best.attempts])
    assert warm.reward == pytest.approx(best.reward) and warm.status == "FEASIBLE"
    unlimited = solve(cell, time_limit=20, model_budget=None)
    assert unlimited.status == "OPTIMAL" and unlimited.reward == pytest.approx(best.reward)


def test_over_the_budget_a_greedy_plan_with_an_attempt_that_fails_still_gives_a_plan():
    """The greedy plan of this product holds an attempt that does not complete, so it cannot be
    returned; with no model built the planner falls back on greedy choices among completing tasks."""
    cell = Cell(generate_product(20, seed=7))
    greedy = cell.run(make_policy("greedy", cell))
    assert not all(a.completed for a in greedy.attempts)
    best = solve(cell, time_limit=20)
    cheap = solve(cell, time_limit=20, model_budget=1)
    assert cheap.status == "FEASIBLE" and "no proof in reach" in cheap.note
    assert all(a.completed for a in cheap.attempts) and validate_plan(cheap.plan, cell.product) == []
    assert cheap.reward <= best.reward + TOL and cheap.bound >= best.reward - TOL


@pytest.mark.parametrize("weights", [(50, 50, 50), (100, 0, 0), (0, 100, 0), (0, 0, 100)])
def test_the_assignment_bound_is_above_every_proven_optimum_and_tighter_than_the_closed_form(weights):
    from hrc_core.rewards import PillarWeights
    for product in (load_product(DATA / "hard_disk_drive.csv"), generate_product(20, seed=1, nominal_times=True)):
        res = solve(Cell(product, CellSettings(weights=PillarWeights(*weights))), time_limit=20)
        assert res.status == "OPTIMAL"
        ab = res.stats["assignment_bound"]
        assert ab >= res.reward - 1e-6 * max(1.0, abs(res.reward))      # a bound, never below a plan
        if weights == (100, 0, 0):      # the cycle's cost dominates: coupling load and assignment is tighter
            assert ab < res.stats["closed_form_bound"]


def test_ctrl_c_during_a_solve_interrupts_the_command_instead_of_ending_the_search(tmp_path):
    # CP-SAT caught SIGINT itself: the solve ended early and the command went on to write a plan
    # (a study told to stop went on with its next rows)
    import signal
    import subprocess
    import sys
    import time
    from hrc_core.generate import generate_product_csv
    product = tmp_path / "gen100.csv"
    product.write_bytes(generate_product_csv(100, 0))
    out = tmp_path / "plan.json"
    proc = subprocess.Popen([sys.executable, "-m", "hrc_core", "optimal", str(product), "--out", str(out),
                             "--economic", "100", "--social", "0", "--environmental", "0",
                             "--time-limit", "6", "--workers", "1"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)                                   # imports done, the solve under way (it needs its 6 s)
    proc.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    _, err = proc.communicate(timeout=60)
    # stopped by the interrupt: "interrupted" (exit 1), or killed by it where the solver's native code
    # has it (-2); not a plan written after a search cut short (exit 0)
    assert proc.returncode in (1, -signal.SIGINT), (proc.returncode, err[-500:])
    assert not out.exists() and time.monotonic() - t0 < 4.0
