"""The event-driven cell (SPEC §2–§3), on small products built to show one rule each,
and property-based over random valid products and seeds."""
from __future__ import annotations


import pytest
from hypothesis import HealthCheck, given, settings as hsettings, strategies as st

from conftest import HEADER, csv_bytes, mini_rows, set_cell
from hrc_core.cell import COBOT, HUMAN, Cell, CellStuck
from hrc_core.generate import generate_product
from hrc_core.plan import episode_plan, validate_plan
from hrc_core.policies import make_policy
from hrc_core.product import Eligibility, ProductError, bits, parse_product
from hrc_core.settings import CellSettings


class Scripted:
    """Picks from a per-operator preference list and records every call."""

    def __init__(self, prefs=None):
        self.prefs = prefs or {}
        self.calls = []

    def __call__(self, ep, op, cands):
        self.calls.append((ep.time, op, list(cands)))
        for i in self.prefs.get(op, []):
            if i in cands:
                return i, "greedy"
        return cands[0], "greedy"


def two_leaves():
    """base(1) - 2, 3, both leaves at level 2: two tasks eligible at t = 0."""
    rows = mini_rows()[:3]
    set_cell(rows, "2", "connections", "1")
    return parse_product(csv_bytes(rows))


def test_person_picks_first_then_cobot_from_what_is_left():
    cell = Cell(two_leaves())
    pol = Scripted()
    cell.run(pol)
    t0, op0, c0 = pol.calls[0]
    t1, op1, c1 = pol.calls[1]
    assert (t0, op0, c0) == (0.0, HUMAN, [1, 2])
    assert (t1, op1, c1) == (0.0, COBOT, [2])


def test_ties_go_to_the_person_first():
    # medium skill, Low difficulty: person 1 unit; cobot High feasibility, Low: 1 unit -> a tie at t = 1
    cell = Cell(two_leaves())
    pol = Scripted()
    ep = cell.run(pol)
    after = [c for c in pol.calls if c[0] == 1.0]
    assert after and after[0][1] == HUMAN
    assert [a.end for a in ep.attempts[:2]] == [1.0, 1.0]
    assert [a.operator for a in ep.attempts[:2]] == [HUMAN, COBOT]


def test_task_never_done_twice_nor_by_both():
    cell = Cell(two_leaves())
    ep = cell.run(Scripted())
    done = [a.task for a in ep.attempts if a.completed]
    assert sorted(done) == [0, 1, 2]


def test_cobot_inactive_without_a_low_task():
    rows = set_cell(mini_rows(), "4", "strength", "10")   # pcb: 18.6, Medium
    p = parse_product(csv_bytes(rows))
    cell = Cell(p)
    ep = cell.episode()
    assert ep.candidates(HUMAN) == [3]
    assert ep.candidates(COBOT) == []                     # waits although feasibility is High
    assert not ep.cobot_collaborative()


def test_cobot_collaborative_may_take_any_open_task():
    rows = set_cell(mini_rows()[:3], "2", "connections", "1")
    set_cell(rows, "2", "strength", "20")                 # cover: High; screw stays Low
    cell = Cell(parse_product(csv_bytes(rows)))
    ep = cell.episode()
    assert ep.candidates(COBOT) == ep.candidates(HUMAN) == [1, 2]


def test_infeasible_closes_the_task_to_that_operator():
    rows = set_cell(mini_rows(), "4", "human_feasibility", "0")   # only the cobot can take the pcb
    cell = Cell(parse_product(csv_bytes(rows)))
    ep = cell.episode()
    att = ep.start(HUMAN, 3, "random")
    assert (att.completed, att.outcome, att.reward, att.end) == (False, "infeasible", -10.0, 3.0)
    assert ep.advance() == HUMAN
    assert 3 not in ep.candidates(HUMAN)
    assert ep.candidates(COBOT) == [3]


def test_cobot_on_high_difficulty_gets_minus_20_and_is_closed():
    rows = set_cell(mini_rows(), "4", "strength", "20")   # pcb 28.6: High
    cell = Cell(parse_product(csv_bytes(rows)))
    ep = cell.episode()
    assert ep.candidates(COBOT) == []                     # inactive: no Low task is eligible
    att = ep.start(COBOT, 3, "random")                    # forced, as a live override could
    assert (att.outcome, att.reward, att.end) == ("infeasible", -20.0, 3.0)
    ep.advance()
    assert ep.closed[COBOT] & (1 << 3)
    assert ep.candidates(HUMAN) == [3]


def test_failed_cobot_task_moves_to_the_person():
    s = CellSettings(failures=True, failure_theta=1e-12)   # every cobot attempt fails
    cell = Cell(two_leaves(), s)
    ep = cell.episode(seed=1)
    att = ep.start(COBOT, 2, "random")
    assert (att.outcome, att.reward, att.completed) == ("failed", -10.0, False)
    ep.advance()
    assert ep.candidates(COBOT) == [1]
    assert 2 in ep.candidates(HUMAN)


def test_failed_task_stays_open_to_the_cobot_when_the_person_cannot_do_it():
    rows = set_cell(mini_rows()[:3], "3", "human_feasibility", "0")
    set_cell(rows, "2", "connections", "1")
    cell = Cell(parse_product(csv_bytes(rows)), CellSettings(failures=True, failure_theta=1e-12))
    ep = cell.episode()
    ep.start(COBOT, 2, "random")
    ep.advance()
    assert 2 in ep.candidates(COBOT)


def test_failures_never_strand_a_run():
    s = CellSettings(failures=True, variable_times=True)
    p = generate_product(40, seed=5)
    cell = Cell(p, s)
    for seed in range(20):
        ep = cell.run(make_policy("random", cell, seed), seed=seed)
        assert ep.done


def test_endless_failures_are_detected():
    rows = set_cell(mini_rows()[:3], "3", "human_feasibility", "0")
    set_cell(rows, "2", "connections", "1")
    cell = Cell(parse_product(csv_bytes(rows)), CellSettings(failures=True, failure_theta=1e-12))
    cell.max_attempts = 6          # the guard (50 per component by default), made small
    with pytest.raises(CellStuck, match="does not end"):
        cell.run(Scripted())


def test_nominal_times_scale_durations_and_the_time_term():
    header = HEADER + ["human_time", "cobot_time"]
    rows = [r + ["10", "30"] for r in mini_rows()]
    p = parse_product(csv_bytes(rows, header))
    cell = Cell(p)
    assert cell.time_unit == 20.0
    ep = cell.episode()
    att = ep.start(HUMAN, 3, "greedy")            # medium skill, Low: 1 unit = 10 s
    assert att.end == 10.0
    # R = q 10 - t (10 s / 20 s mean) - H 0 - E 1 (High ergonomic) + p (-10)
    assert att.reward == pytest.approx(10 - 0.5 - 0 - 1.0 - 10)


def test_variable_times_add_from_the_vector():
    s = CellSettings(variable_times=True, time_variations=(5,))
    cell = Cell(two_leaves(), s)
    ep = cell.run(Scripted())
    assert all(a.end - a.start == 6.0 for a in ep.attempts)


def test_same_seed_same_episode_and_seeds_matter():
    s = CellSettings(variable_times=True, failures=True)
    p = generate_product(35, seed=3)
    cell = Cell(p, s)
    runs = [cell.run(make_policy("random", cell, 7), seed=7).attempts for _ in range(2)]
    assert runs[0] == runs[1]
    others = {tuple(cell.run(make_policy("random", cell, 7), seed=k).attempts) for k in range(8)}
    assert len(others) > 1


def test_settings_that_strand_a_task_are_refused():
    rows = set_cell(mini_rows(), "3", "human_feasibility", "0")   # cobot-only, Low at default thresholds
    p = parse_product(csv_bytes(rows))
    with pytest.raises(ProductError, match="only the cobot"):
        Cell(p, CellSettings().replace(thresholds=type(CellSettings().thresholds)(TD1=5, TD2=19)))


# ---------------------------------------------------------------- properties
@hsettings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 30), seed=st.integers(0, 10**6), skill=st.sampled_from(["acceptable", "medium", "high"]),
       variable=st.booleans(), failures=st.booleans(), precedence=st.booleans(),
       policy=st.sampled_from(["random", "greedy"]), ep_seed=st.integers(0, 10**6))
def test_every_simulated_plan_is_valid(n, seed, skill, variable, failures, precedence, policy, ep_seed):
    p = generate_product(n, seed=seed, precedence=precedence)
    cell = Cell(p, CellSettings(skill=skill, variable_times=variable, failures=failures))
    ep = cell.run(make_policy(policy, cell, ep_seed), seed=ep_seed)
    plan = episode_plan(ep)
    assert validate_plan(plan, p) == []
    completed = [a.task for a in plan.attempts if a.completed]
    assert sorted(completed) == sorted(p.ids)


@hsettings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 25), seed=st.integers(0, 10**6), skill=st.sampled_from(["acceptable", "medium", "high"]),
       uncertain=st.booleans(), nominal=st.booleans())
def test_fuzzy_outcomes_and_copilot_plans_are_valid(n, seed, skill, uncertain, nominal):
    p = generate_product(n, seed=seed, nominal_times=nominal)
    cell = Cell(p, CellSettings(skill=skill, outcome_model="fuzzy", variable_times=uncertain, failures=uncertain))
    ep = cell.run(make_policy("fuzzy", cell, seed), seed=seed)
    assert validate_plan(episode_plan(ep), p) == []


def test_open_tasks_is_the_one_rule_of_what_an_override_may_pick():
    """Eligible, not the other's current task, not closed to the operator, not its own current task."""
    s = CellSettings(failures=True, failure_theta=1e-12)   # every cobot attempt fails
    cell = Cell(two_leaves(), s)
    ep = cell.episode(seed=1)
    assert ep.open_tasks(HUMAN) == ep.open_tasks(COBOT) == [1, 2]   # the base (0) is not eligible
    ep.start(COBOT, 2, "random")
    assert ep.open_tasks(HUMAN) == [1] and ep.open_tasks(COBOT) == [1]   # 2 is the cobot's
    ep.start(HUMAN, 1, "random")
    assert ep.open_tasks(HUMAN) == [] and ep.open_tasks(COBOT) == []
    ep.advance()                                      # the person ends 1 first, then the cobot fails 2
    ep.advance()
    assert 2 not in ep.open_tasks(COBOT) and 2 in ep.open_tasks(HUMAN)    # closed to the cobot
    assert ep.why_not_start(COBOT, 2) == "closed to this operator after an earlier attempt"


def test_cancel_gives_the_task_back_and_the_clock_never_runs_backwards():
    cell = Cell(two_leaves())
    ep = cell.episode()
    ep.start(HUMAN, 1, "greedy")
    assert 1 not in ep.open_tasks(COBOT)
    dropped = ep.cancel(HUMAN)
    assert dropped.task == 1 and ep.current[HUMAN] is None and ep.attempts == []
    assert 1 in ep.open_tasks(COBOT) and ep.cancel(HUMAN) is None
    ep.move_clock(2.0)
    with pytest.raises(ValueError, match="before the last event"):
        ep.move_clock(1.0)


def test_replay_refuses_a_start_the_cell_would_not_allow():
    cell = Cell(two_leaves())
    refused = []
    begun = cell.episode().replay([("a", HUMAN, 0, 0.0, 1.0, True, "done", "optimal"),     # base first: not eligible
                                   ("b", HUMAN, 1, 0.0, 1.0, True, "done", "optimal")],
                                  on_refused=lambda k, t, why: refused.append((k, why)))
    assert refused == [("a", "not eligible yet (precedence)")]
    assert list(begun) == ["b"]


# ---------------------------------------------------------------- issue 16: the kept eligible set
def _bits_loop(mask):
    out = []
    while mask:
        low = mask & -mask
        out.append(low.bit_length() - 1)
        mask ^= low
    return out


def _eligible_from_scratch(product, removed):
    """SPEC §1.2/§1.3 worked out from the removed set alone, as a bit mask."""
    idx = {c.id: i for i, c in enumerate(product.components)}
    left = [i for i in range(product.n) if not removed >> i & 1]
    if product.uses_precedence:
        ok = [i for i in left if all(removed >> idx[p] & 1 for p in product.components[i].predecessors)]
    else:
        if not left:
            return 0
        top = max(product.levels[i] for i in left)
        ok = [i for i in left if product.levels[i] == top
              or (product.levels[i] == top - 1
                  and any(removed >> idx[nb] & 1 for nb in product.graph.neighbors(product.components[i].id)))]
    return sum(1 << i for i in ok)


def test_bits_unpacks_large_masks_as_the_loop_does():
    import random
    rng = random.Random(5)
    for _ in range(500):
        n = rng.choice([1, 7, 16, 17, 40, 300, 2500])
        m = rng.getrandbits(n) & rng.getrandbits(n) | (rng.getrandbits(n) if rng.random() < 0.3 else 0)
        got = bits(m)
        assert got == _bits_loop(m) and all(type(i) is int for i in got)
    assert bits(0) == [] and bits((1 << 3000) - 1) == list(range(3000))


@hsettings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(n=st.integers(1, 60), seed=st.integers(0, 10**6), precedence=st.booleans(), order=st.randoms())
def test_the_kept_eligible_set_is_the_one_worked_out_from_scratch(n, seed, precedence, order):
    product = generate_product(n, seed, precedence=precedence)
    el = Eligibility(product)
    removed = 0
    while True:
        assert el.mask == _eligible_from_scratch(product, removed)
        if not el.mask:
            break
        i = order.choice(bits(el.mask))
        el.remove(i)
        removed |= 1 << i
    assert el.done and removed == (1 << n) - 1
    el.reset()
    assert el.mask == _eligible_from_scratch(product, 0)


def _runs(product, settings):
    """Attempts and rewards of a short training run, its plan, and greedy and random episodes."""
    from hrc_core.training import TrainingSettings, train, trained_plan
    cell = Cell(product, settings)
    trained, result = train(cell, TrainingSettings(episodes=3, early_stop=None))
    plan = trained_plan(trained, result)
    eps = [cell.run(make_policy(p, cell), seed=s) for p in ("greedy", "random") for s in (0, 1)]
    return (result.rewards_total, result.decisions, [tuple(a) for a in plan.attempts], plan.kpis,
            [[tuple(a) for a in ep.attempts] for ep in eps])


@pytest.mark.parametrize("n, precedence, uncertain", [(45, False, False), (45, True, False), (30, False, True)])
def test_plans_are_those_of_the_straightforward_eligibility(monkeypatch, n, precedence, uncertain):
    """The eligible set kept as components come off and bits() through numpy (issue 16) give the
    very plans and rewards of the eligible set worked out from scratch at every read and the bit loop."""
    import hrc_core.cell as cell_module
    import hrc_core.product as product_module
    product = generate_product(n, 3, precedence=precedence)
    settings = CellSettings(variable_times=uncertain, failures=uncertain)
    fast = _runs(product, settings)
    monkeypatch.setattr(product_module.Eligibility, "mask",
                        property(lambda el: _eligible_from_scratch(product, el.removed)))
    for module in (cell_module, product_module):
        monkeypatch.setattr(module, "bits", _bits_loop)
    slow = _runs(product, settings)
    assert fast == slow
