"""hrc_core.dashboard.plan_result: the lines the Plan page writes about a run's result."""
from __future__ import annotations


def test_training_caption_says_which_agents_made_the_plan():
    from hrc_core.dashboard.plan_result import training_caption
    tr = {"episode_rewards": [1.0] * 30, "wall_seconds": 2.04, "kept_episode": 12}
    line = training_caption("meter", tr, run_id=4)
    assert line.startswith("meter: trained for 30 episodes in 2.0 s")
    assert "after episode 12" in line and "run #4" in line
    assert "before training" in training_caption("meter", {**tr, "kept_episode": 0})
    assert "already equals the proven optimum" in training_caption("meter", {**tr, "kept_episode": 0},
                                                                   equals_optimum=True)
    plain = training_caption("meter", {**tr, "kept_episode": None}, stopped=True)
    assert "episode 12" not in plain and "untrained" not in plain and "trained so far" in plain
    assert "best agents so far" in training_caption("meter", tr, stopped=True)
    assert training_caption("meter", None) == "meter: trained for 0 episodes in 0.0 s."
    early = training_caption("meter", {**tr, "episode_rewards": [1.0] * 40, "early_stop_episode": 40})
    assert "training stopped by itself after episode 40, as no better plan had turned up since episode 12" in early
    assert "stopped by itself" not in line
    none = training_caption("meter", {**tr, "kept_episode": 0, "early_stop_episode": 30})
    assert "since episode 0" not in none and "after episode 30, as no better plan had turned up" in none


def test_the_disturbance_line_reads_the_handed_over_methods_evaluation():
    from hrc_core.dashboard.plan_result import disturbance_line
    from hrc_core.plan import Plan
    plan = Plan(product={}, settings={"method": "exact"}, attempts=[], kpis={},
                extra={"candidates": {"exact": {"evaluation": {"episodes": 100, "mean_makespan": 1234.4,
                                                               "p95_makespan": 1500.2, "mean_reward": 10.5,
                                                               "p5_reward": 2.25}}}})
    line = disturbance_line(plan, "s")
    assert "mean cycle 1,234 s" in line and "95 % of cycles under 1,500 s" in line and "100 simulated runs" in line
    assert disturbance_line(Plan(product={}, settings={"method": "exact"}, attempts=[], kpis={})) is None
