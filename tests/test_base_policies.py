"""hrc_core/base_policies.py: random, greedy, the copilot alone, and a plan's lists played with
repair (repair_failure, list_choice, FixedListPolicy), with the rule they keep that the cell must
not stall (hrc_core.cell.waiting_stalls)."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core import Cell, CellSettings, load_product
from hrc_core.base_policies import (Copilot, FixedListPolicy, GreedyPolicy, RandomPolicy, list_choice,
                                    repair_failure)
from hrc_core.cell import COBOT, HUMAN, Attempt, waiting_stalls
from hrc_core.generate import generate_product
from hrc_core.policies import make_policy


@pytest.fixture(scope="module")
def meter():
    return load_product(DATA / "electric_meter.csv")


# ---------------------------------------------------------------- random, greedy, the copilot
def test_greedy_takes_the_highest_immediate_reward():
    p = generate_product(30, seed=2)
    cell = Cell(p)
    ep = cell.episode()
    greedy = GreedyPolicy()
    for op in (HUMAN, COBOT):
        cands = ep.candidates(op)
        if cands:
            task, who = greedy(ep, op, cands)
            assert who == "greedy"
            assert cell.expected_reward(ep, op, task) == max(cell.expected_reward(ep, op, i) for i in cands)


def test_random_is_seeded_and_picks_candidates():
    a, b = RandomPolicy(3), RandomPolicy(3)
    p = generate_product(10, seed=1)
    ep = Cell(p).episode()
    cands = [0, 4, 7]
    picks_a = [a(ep, HUMAN, cands)[0] for _ in range(20)]
    picks_b = [b(ep, HUMAN, cands)[0] for _ in range(20)]
    assert picks_a == picks_b and set(picks_a) <= set(cands) and len(set(picks_a)) > 1


def test_copilot_picks_the_most_effective_and_is_evaluated_once():
    p = load_product(DATA / "electric_meter.csv")
    cell = Cell(p)
    cop = Copilot(cell)
    assert cop.effectiveness[HUMAN].shape == (p.n,)
    ep = cell.episode()
    cands = ep.candidates(HUMAN)
    task, who = cop(ep, HUMAN, cands)
    assert who == "fuzzy"
    assert cop.effectiveness[HUMAN][task] == max(cop.effectiveness[HUMAN][i] for i in cands)


# ---------------------------------------------------------------- a plan's lists with repair
def test_fixed_lists_follow_their_order_and_repair_failures():
    from hrc_core.plan import episode_plan, validate_plan
    p = load_product(DATA / "electric_meter.csv")
    cell = Cell(p)
    ep = cell.run(make_policy("greedy", cell))
    lists = {op: [a.task for a in sorted(ep.attempts, key=lambda a: a.start) if a.operator == op and a.completed]
             for op in (HUMAN, COBOT)}
    fixed = FixedListPolicy(lists, "greedy")
    again = cell.run(fixed)
    assert [(a.task, a.operator) for a in again.attempts] == [(a.task, a.operator) for a in ep.attempts]
    assert fixed.repairs == 0
    uncertain = Cell(p, CellSettings(failures=True, variable_times=True))
    for seed in range(30):
        fixed.reset()
        run = uncertain.run(fixed, seed=seed)
        assert validate_plan(episode_plan(run), p) == []
        failed = [a.task for a in run.attempts if a.outcome == "failed"]
        assert all(any(b.task == t and b.operator == HUMAN and b.completed for b in run.attempts)
                   for t in failed if uncertain.human_can & (1 << t))


def test_fixed_lists_retry_a_failed_task_only_the_cobot_can_do():
    """A cobot failure on a task the person cannot complete puts it back at the front of the
    cobot's list; it was dropped from both lists before, and the cell stalled (found on generated
    100 under uncertainty with the repair policy)."""
    from hrc_core.plan import episode_plan, validate_plan
    p = generate_product(100, 0)
    ep = Cell(p).run(make_policy("greedy", Cell(p)))
    lists = {op: [a.task for a in sorted(ep.attempts, key=lambda a: a.start) if a.operator == op and a.completed]
             for op in (HUMAN, COBOT)}
    fixed = FixedListPolicy(lists, "greedy")
    uncertain = Cell(p, CellSettings(failures=True, variable_times=True))
    exercised = 0
    for seed in range(40):
        fixed.reset()
        run = uncertain.run(fixed, seed=seed)
        assert validate_plan(episode_plan(run), p) == []
        exercised += sum(a.outcome == "failed" and a.operator == COBOT and not uncertain.human_can >> a.task & 1
                         for a in run.attempts)
    assert exercised > 0


def test_a_fixed_list_puts_an_interrupted_task_first_for_the_cobot(meter):
    cell = Cell(meter, CellSettings(cobot_mtbf=3.0, cobot_mttr=1.0))
    pol = make_policy("repair", cell)
    lists = {op: list(v) for op, v in pol.planned.items()}
    fixed = FixedListPolicy(lists)
    ep = cell.episode(seed=2)
    ep.offer(fixed)
    while ep.current[COBOT] is None:
        ep.advance()
        ep.offer(fixed)
    task = ep.current[COBOT].task
    ep.stop_cobot()
    fixed._update(ep)
    assert fixed.lists[COBOT][0] == task


# ---------------------------------------------------------------- the cell must not stall
# On the electric meter at t = 0 tasks 9 and 24 are open to both operators (the cobot collaborative),
# task 5 to neither (not eligible yet).

def test_the_meters_first_state_is_the_one_these_tests_assume(meter):
    ep = Cell(meter).episode()
    assert ep.candidates(HUMAN) == [9, 24] and ep.candidates(COBOT) == [9, 24]


def test_waiting_never_stalls_while_the_other_operator_works(meter):
    cell = Cell(meter)
    for op in (HUMAN, COBOT):
        ep = cell.episode()
        ep.start(1 - op, 9, "greedy")
        assert not waiting_stalls(ep, op)
        assert not waiting_stalls(ep, op, other_decided=True)
        assert not waiting_stalls(ep, op, other_tasks=[5])


def test_the_person_may_wait_for_an_idle_cobot_only_when_it_has_something_to_start(meter):
    cell = Cell(meter)
    ep = cell.episode()
    assert not waiting_stalls(ep, HUMAN)                    # the cobot, offered next, can start 9 or 24
    assert waiting_stalls(ep, HUMAN, other_decided=True)    # ... unless it has decided already
    ep.closed[COBOT] |= (1 << 9) | (1 << 24)
    assert waiting_stalls(ep, HUMAN)                        # nothing is open to the cobot
    stopped = cell.episode()
    stopped.stop_cobot()
    assert waiting_stalls(stopped, HUMAN)                   # a stopped cobot starts nothing


def test_the_cobot_may_not_wait_for_an_idle_person_who_has_decided(meter):
    ep = Cell(meter).episode()
    assert waiting_stalls(ep, COBOT)                        # the person was offered first and is idle
    assert not waiting_stalls(ep, COBOT, other_decided=False)
    ep.closed[HUMAN] |= (1 << 9) | (1 << 24)
    assert waiting_stalls(ep, COBOT, other_decided=False)


def test_an_other_operator_playing_a_list_starts_only_its_lists_open_tasks(meter):
    ep = Cell(meter).episode()
    assert waiting_stalls(ep, HUMAN, other_tasks=[5])       # open to the cobot: 9, 24; its list: 5
    assert waiting_stalls(ep, HUMAN, other_tasks=[])
    assert not waiting_stalls(ep, HUMAN, other_tasks=[5, 24])


def test_list_choice_takes_its_own_lists_first_open_task(meter):
    ep = Cell(meter).episode()
    assert list_choice({HUMAN: [5, 24, 9], COBOT: []}, ep, HUMAN, ep.candidates(HUMAN)) == (24, HUMAN)


def test_list_choice_waits_while_the_other_operator_works_or_has_its_own_task(meter):
    cell = Cell(meter)
    ep = cell.episode()
    lists = {HUMAN: [5], COBOT: [24]}
    assert list_choice(lists, ep, HUMAN, ep.candidates(HUMAN)) is None     # the cobot will start 24
    ep.start(COBOT, 9, "optimal")
    assert list_choice(lists, ep, HUMAN, ep.candidates(HUMAN)) is None     # the cobot works
    # the cobot waits for the idle person whose list has 9 open (list_choice does not ask
    # whether the person has decided already)
    ep = cell.episode()
    assert list_choice({HUMAN: [9], COBOT: [5]}, ep, COBOT, ep.candidates(COBOT)) is None


def test_list_choice_takes_the_others_first_open_task_where_the_cell_would_stall(meter):
    ep = Cell(meter).episode()
    ep.closed[COBOT] |= 1 << 24                    # the cobot's own list has nothing open to it
    lists = {HUMAN: [5], COBOT: [5, 24]}
    assert list_choice(lists, ep, HUMAN, ep.candidates(HUMAN)) == (24, COBOT)


def test_repair_failure_moves_a_failed_cobot_task_to_the_person_or_back_to_the_cobot():
    def attempt(op, task, outcome):
        return Attempt(task, op, 0.0, 1.0, outcome == "done", outcome, 0.0, 0.0, False, "optimal")
    lists = {HUMAN: [1], COBOT: [2, 3]}
    assert repair_failure(lists, attempt(COBOT, 3, "failed"), human_can=0b1111)
    assert lists == {HUMAN: [3, 1], COBOT: [2]}
    assert not repair_failure(lists, attempt(COBOT, 2, "failed"), human_can=0b0011)   # only the cobot can
    assert lists == {HUMAN: [3, 1], COBOT: [2]}
    assert not repair_failure(lists, attempt(HUMAN, 1, "failed"), human_can=0b1111)
    assert not repair_failure(lists, attempt(COBOT, 2, "done"), human_can=0b1111)
    assert lists == {HUMAN: [3, 1], COBOT: [2]}
