"""The built-in policies by name (make_policy) and those that solve the exact model: repair, rolling,
lookahead (hrc_core/policies.py; random, greedy, the copilot and the fixed lists are in
test_base_policies.py)."""
from __future__ import annotations

from conftest import DATA
from hrc_core import Cell, CellSettings, load_product
from hrc_core.cell import COBOT, HUMAN
from hrc_core.generate import generate_product
from hrc_core.policies import make_policy

import pytest


def test_copilot_and_greedy_beat_random_on_average():
    p = load_product(DATA / "electric_meter.csv")
    cell = Cell(p)
    rnd = sum(cell.run(make_policy("random", cell, s), seed=s).total_reward for s in range(20)) / 20
    assert cell.run(make_policy("greedy", cell)).total_reward > rnd
    assert cell.run(make_policy("fuzzy", cell)).total_reward > rnd


def test_unknown_policy():
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("clever", Cell(generate_product(3)))


def test_a_policy_may_wait():
    p = load_product(DATA / "hard_disk_drive.csv")
    cell = Cell(p)
    greedy = make_policy("greedy", cell)
    # the person waits whenever the cobot could take something
    ep = cell.run(lambda ep, op, c: None if op == HUMAN and ep.cobot_collaborative() and ep.current[COBOT] is None
                  else greedy(ep, op, c))
    assert ep.done
    from hrc_core.cell import CellStuck
    with pytest.raises(CellStuck):
        cell.run(lambda ep, op, c: None)


def test_rolling_finds_the_proven_optimum_in_a_deterministic_cell():
    """With nothing uncertain, rolling plays the exact planner's optimum, and nothing leaves its
    forecast, so it never re-solves."""
    from hrc_core import Cell, CellSettings, load_product
    from hrc_core.exact import solve
    from hrc_core.policies import RollingPolicy
    from conftest import DATA
    cell = Cell(load_product(DATA / "hard_disk_drive.csv"), CellSettings())
    best = solve(cell, time_limit=10, workers=1)
    policy = RollingPolicy(cell, time_limit=0.3)
    ep = cell.run(policy)
    assert ep.total_reward == pytest.approx(best.reward)
    assert len(policy.decision_seconds) >= 15 and policy.solves == 0


def test_rolling_replans_from_the_state_after_a_failure():
    """Every cobot attempt fails: the re-solve sees the task closed to the cobot and gives it to
    the person; the episode ends with every component removed and the plan is valid."""
    from hrc_core import Cell, CellSettings, load_product
    from hrc_core.plan import episode_plan, validate_plan
    from hrc_core.policies import RollingPolicy
    from conftest import DATA
    product = load_product(DATA / "hard_disk_drive.csv")
    cell = Cell(product, CellSettings(failures=True, failure_theta=1e-12, variable_times=True))
    ep = cell.run(RollingPolicy(cell, time_limit=0.2), seed=4)
    failed = [a.task for a in ep.attempts if a.outcome == "failed"]
    assert failed and ep.done
    assert all(any(b.task == i and b.operator == HUMAN and b.completed for b in ep.attempts)
               for i in failed if cell.human_can >> i & 1)
    plan = episode_plan(ep, {"policy": "rolling", "exploration": "none", "episodes": 0, "seed": 4})
    assert validate_plan(plan, product) == []


def test_rolling_never_adopts_a_re_solved_plan_that_scores_less():
    """SPEC §3.2: a re-solve replaces the plan being played only when it scores more on the nominal
    model from now. A solver that gives every task to the cobot (which cannot do all of them) is never
    followed: rolling then plays exactly repair's episode, failures and all."""
    from hrc_core import Cell, CellSettings, load_product
    from hrc_core.policies import RollingPolicy, make_policy
    from conftest import DATA
    cell = Cell(load_product(DATA / "hard_disk_drive.csv"), CellSettings(failures=True, variable_times=True))
    policy = RollingPolicy(cell, time_limit=0.05)
    calls = []

    def bad_schedule(ep, hint=None):
        calls.append(ep.time)
        left = [i for i in range(cell.n) if not ep.removed >> i & 1 and not ep.busy >> i & 1]
        return {i: (COBOT, ep.time + k) for k, i in enumerate(left)}
    policy.planner.schedule = bad_schedule
    for seed in range(3):
        ep = cell.run(policy, seed=seed)
        repair = cell.run(make_policy("repair", cell), seed=seed)
        assert [(a.task, a.operator, a.start, a.outcome) for a in ep.attempts] == \
            [(a.task, a.operator, a.start, a.outcome) for a in repair.attempts]
    assert calls and policy.switches == 0


@pytest.mark.parametrize("name", ["random", "greedy", "fuzzy", "repair", "rolling"])
def test_every_built_in_policy_plays_any_episodes_in_any_order_as_a_fresh_one(name):
    from conftest import csv_bytes, mini_rows
    from hrc_core.product import parse_product
    cell = Cell(parse_product(csv_bytes(mini_rows()), "mini"), CellSettings(failures=True, variable_times=True))
    reused = make_policy(name, cell, 1)
    seeds = [4, 2, 4, 7]
    again = [[(a.task, a.operator, a.end) for a in cell.run(reused, seed=s).attempts] for s in seeds]
    fresh = [[(a.task, a.operator, a.end) for a in cell.run(make_policy(name, cell, 1), seed=s).attempts]
             for s in seeds]
    assert again == fresh
