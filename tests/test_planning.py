"""hrc_core.planning: the plan handed over is the best the product knows (SPEC §5)."""
from __future__ import annotations

import json

import pytest

from conftest import DATA, FIXTURES
from hrc_core.cell import Cell
from hrc_core.cli import main
from hrc_core.plan import Plan, validate_plan
from hrc_core.planning import (CANDIDATES, SCORE_EPISODES, Candidate, PlanningResult, best_plan, choose,
                               copilot_candidate, exact_candidate, headline)
from hrc_core.product import load_product
from hrc_core.rewards import PillarWeights
from hrc_core.settings import CellSettings
from hrc_core.training import PRESETS, TrainingSettings

LAPTOP = FIXTURES / "laptop_seconds.csv"
"""A 20-component laptop written from data/template.csv, times in seconds: a user's product nobody tuned on."""
CORNERS = [(50, 50, 50), (100, 0, 0), (0, 100, 0), (0, 0, 100)]


def _cell(path, weights=(50, 50, 50), **kw) -> Cell:
    return Cell(load_product(path), CellSettings(weights=PillarWeights(*weights), **kw))


def test_on_the_laptop_plan_hands_over_at_least_the_proven_optimum_where_training_loses_to_it(tmp_path, capsys):
    # before the planning path, ``plan`` handed over the learned plan: 280.68 against the optimum's 288.73
    out, opt = tmp_path / "plan.json", tmp_path / "opt.json"
    assert main(["plan", str(LAPTOP), "--out", str(out)]) == 0
    assert main(["optimal", str(LAPTOP), "--out", str(opt)]) == 0
    capsys.readouterr()
    plan, optimum = Plan.from_json(out.read_text()), Plan.from_json(opt.read_text())
    cands = plan.extra["candidates"]
    assert cands["learned"]["score"] < cands["exact"]["score"]         # training alone loses here
    assert plan.kpis["episode_reward"] >= optimum.kpis["episode_reward"] - 1e-9
    assert plan.settings["method"] == "exact" and cands["exact"]["status"] == "OPTIMAL"
    assert validate_plan(plan, load_product(LAPTOP)) == []


@pytest.mark.parametrize("weights", CORNERS)
@pytest.mark.parametrize("path", [LAPTOP, DATA / "hard_disk_drive.csv"])
def test_at_every_corner_of_the_weights_the_plan_is_the_best_candidate(path, weights):
    res = best_plan(_cell(path, weights), TrainingSettings(episodes=20))
    cands = res.candidates
    assert set(cands) == set(CANDIDATES)
    best = res.plan.kpis["episode_reward"]
    for c in cands.values():
        assert best >= c.score - 1e-9, (c.method, c.score, best)
    ex = cands["exact"]
    if abs(ex.score - best) <= 1e-9:                                    # a tie with the exact plan: no longer
        assert res.plan.kpis["makespan"] <= ex.makespan + 1e-9
    assert res.plan.settings["method"] == res.method
    assert validate_plan(res.plan, load_product(path)) == []
    assert set(res.plan.extra["candidates"]) == set(CANDIDATES)


def test_method_hands_over_that_candidate_whatever_it_scores(tmp_path, capsys):
    for method in ("learned", "exact", "copilot"):
        out = tmp_path / f"{method}.json"
        assert main(["plan", str(LAPTOP), "--out", str(out), "--method", method, "--episodes", "10"]) == 0
        plan = Plan.from_json(out.read_text())
        assert plan.settings["method"] == method
        assert plan.kpis == plan.extra["candidates"][method]["kpis"]
    stdout = capsys.readouterr().out
    assert "copilot plan" in stdout and "learned plan" in stdout
    thesis = tmp_path / "thesis.json"                                   # the thesis preset implies learned
    assert main(["plan", str(DATA / "hard_disk_drive.csv"), "--out", str(thesis), "--preset", "thesis",
                 "--episodes", "5"]) == 0
    plan = Plan.from_json(thesis.read_text())
    assert plan.settings["method"] == "learned" and set(plan.extra["candidates"]) == {"learned"}


def test_the_agents_are_anchored_to_the_exact_plan_on_a_deterministic_cell():
    res = best_plan(_cell(LAPTOP), TrainingSettings(episodes=5))
    assert res.trained.anchor is not None
    exact = [a for a in sorted(res.candidates["exact"].plan.attempts, key=lambda a: a.start) if a.completed]
    lists = {op: [res.trained.cell.task_id(i) for i in v] for op, v in res.trained.anchor.lists.items()}
    assert lists[0] == [a.task for a in exact if a.operator == "human"]
    assert lists[1] == [a.task for a in exact if a.operator == "cobot"]
    assert res.plan.settings["anchor"] is True


def test_the_same_seed_gives_the_same_plan():
    a = best_plan(_cell(LAPTOP, (100, 0, 0)), TrainingSettings(episodes=15, seed=3))
    b = best_plan(_cell(LAPTOP, (100, 0, 0)), TrainingSettings(episodes=15, seed=3))
    assert a.plan.attempts == b.plan.attempts and a.plan.kpis == b.plan.kpis and a.method == b.method
    assert ({m: (c.score, c.plan.kpis) for m, c in a.candidates.items()}
            == {m: (c.score, c.plan.kpis) for m, c in b.candidates.items()})
    assert a.training.rewards_total == b.training.rewards_total


def test_under_uncertainty_candidates_are_scored_on_many_episodes_and_the_best_policy_is_played():
    cell = _cell(DATA / "hard_disk_drive.csv", failures=True, variable_times=True)
    res = best_plan(cell, TrainingSettings.of(episodes=10, validation=10, validation_confirm=0))
    for c in res.candidates.values():
        assert c.se is not None and c.plan.extra.get("candidates") is None
    scores = {m: c.score for m, c in res.candidates.items()}
    assert res.method == max(scores, key=scores.get) or scores[res.method] == max(scores.values())
    summary = res.plan.extra["candidates"]["exact"]
    assert summary["score_episodes"] == SCORE_EPISODES and summary["status"] == "OPTIMAL"
    assert res.candidates["exact"].plan.settings["policy"] == "repair"  # the nominal optimum with repair
    assert validate_plan(res.plan, cell.product) == []
    assert "under variable times or failures" in res.headline() or res.method == "exact"


def test_without_the_crisp_model_the_exact_planner_is_skipped_and_said_so():
    res = best_plan(_cell(DATA / "hard_disk_drive.csv", outcome_model="fuzzy"), TrainingSettings(episodes=5))
    ex = res.candidates["exact"]
    assert ex.plan is None and ex.status == "skipped" and "crisp" in ex.message
    assert res.method in ("learned", "copilot")
    assert res.plan.extra["candidates"]["exact"]["kpis"] is None


def test_choose_breaks_ties_by_makespan_then_by_the_order_of_the_methods():
    plan = Plan.from_json(json.dumps({"schema": "hrc-plan/2", "product": {}, "settings": {}, "attempts": [],
                                      "kpis": {"makespan": 10, "episode_reward": 5}}))
    short = Plan.from_json(json.dumps({"schema": "hrc-plan/2", "product": {}, "settings": {}, "attempts": [],
                                       "kpis": {"makespan": 8, "episode_reward": 5}}))
    c = {"exact": Candidate("exact", plan, 5.0), "learned": Candidate("learned", plan, 5.0),
         "copilot": Candidate("copilot", short, 5.0)}
    assert choose(c) == "copilot"
    c["copilot"] = Candidate("copilot", plan, 5.0)
    assert choose(c) == "exact"
    c["learned"] = Candidate("learned", plan, 5.5)
    assert choose(c) == "learned"
    c["exact"] = Candidate("exact", None, None, status="skipped")
    assert choose(c) == "learned"
    # the same reward summed in another order is a tie, not a win
    c = {"exact": Candidate("exact", plan, 150.9), "learned": Candidate("learned", plan, 150.9 + 3e-12)}
    assert choose(c) == "exact"


def test_the_headline_says_how_the_plan_came_to_be_in_plain_words():
    cell = _cell(DATA / "hard_disk_drive.csv")
    ex, _ = exact_candidate(cell)
    cop = copilot_candidate(cell)
    cands = {"exact": ex, "copilot": cop}
    assert headline("exact", cands).startswith("proven optimal")
    ex.status, ex.gap = "FEASIBLE", 0.021
    assert headline("exact", cands) == "the exact planner's best plan found, within 2.1 % of the bound"
    better = Candidate("learned", ex.plan, ex.score + 0.4)
    assert headline("learned", {**cands, "learned": better}, uncertain=True) == (
        "the learned agents beat the exact plan by 0.40 under variable times or failures")
    res = PlanningResult(ex.plan, "exact", cands)
    assert res.headline() == headline("exact", cands)


def test_the_thesis_preset_is_not_anchored_and_trains_as_the_thesis():
    res = best_plan(_cell(DATA / "hard_disk_drive.csv"), PRESETS["thesis"].replace(episodes=5), method="learned")
    assert res.trained.anchor is None and "exact" not in res.candidates


def test_the_exact_solve_with_two_threads_repeats_its_plan():
    # the hard disk drive has many tied optima: the free-running portfolio may return any of them
    cell = _cell(DATA / "hard_disk_drive.csv", (20, 80, 0))
    plans = [exact_candidate(cell)[0].plan for _ in range(3)]
    assert all(p.attempts == plans[0].attempts for p in plans)
