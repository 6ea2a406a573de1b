"""Training the dual DQN, the collaborative intelligence module, the trained plan, saving agents."""
from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import DATA
from hrc_core import Cell, CellSettings, Plan, generate_product, load_product, validate_plan
from hrc_core.agents import DQNConfig
from hrc_core.cli import main
from hrc_core.training import (PRESETS, AgentsError, TrainedAgents, TrainingResult, TrainingSettings, convergence_episode,
                               flat_rewards, train, trained_plan)

FAST = TrainingSettings(episodes=12)
OFF13 = dict(validation=0, failure_prior=False, anchor=False)
"""The settings issue 13 added, switched off."""
OFF = dict(OFF13, nominal_training=True)
"""The training of before issue 13 (which learned on the nominal cell by default)."""


@pytest.fixture(scope="module")
def hdd():
    return load_product(DATA / "hard_disk_drive.csv")


def test_same_seed_same_rewards_and_plan_bit_for_bit(hdd):
    cell = Cell(hdd, CellSettings(variable_times=True, failures=True))
    runs = [train(cell, FAST.replace(seed=5)) for _ in range(2)]
    (a1, r1), (a2, r2) = runs
    assert r1.rewards_total == r2.rewards_total and r1.rewards_human == r2.rewards_human
    assert _same_but_wall(trained_plan(a1, r1), trained_plan(a2, r2))


def _same_but_wall(p1: Plan, p2: Plan) -> bool:
    """Equal plan files, the wall time of training aside."""
    d1, d2 = json.loads(p1.to_json()), json.loads(p2.to_json())
    d1["training"].pop("wall_seconds")
    d2["training"].pop("wall_seconds")
    return d1 == d2


def test_seed_matters(hdd):
    cell = Cell(hdd)
    r1 = train(cell, FAST.replace(seed=1))[1].rewards_total
    r2 = train(cell, FAST.replace(seed=2))[1].rewards_total
    assert r1 != r2


def test_epsilon_decays_per_episode_and_copilot_share(hdd):
    cell = Cell(hdd)
    _, res = train(cell, FAST.replace(epsilon=0.8, epsilon_decay=0.5))
    assert res.epsilons == pytest.approx([0.8 * 0.5 ** k for k in range(12)])
    assert res.copilot_share[0] > 0.3 and res.copilot_share[-1] < 0.1
    _, none = train(cell, FAST.replace(exploration="none", epsilon=0.8))
    assert set(none.copilot_share) == {0.0}


def test_explorer_decides_in_training(hdd):
    cell = Cell(hdd)
    seen = set()
    orig = cell.run

    def spy(policy, seed=0):
        ep = orig(policy, seed)
        seen.update(a.decided_by for a in ep.attempts)
        return ep

    cell.run = spy
    train(cell, FAST.replace(epsilon=0.9, exploration="random"))
    assert seen == {"rl", "random"}
    seen.clear()
    train(cell, FAST.replace(epsilon=0.9, exploration="fuzzy"))
    assert seen == {"rl", "fuzzy"}


def test_on_progress_every_episode_and_can_stop(hdd):
    cell = Cell(hdd)
    calls = []
    _, res = train(cell, FAST, lambda info: calls.append(info.episode))
    assert calls == list(range(1, 13)) and not res.stopped
    _, res = train(cell, FAST, lambda info: info.episode < 4)
    assert len(res.rewards_total) == 4 and res.stopped
    # a stopped run still returns the best agents seen so far
    g15 = Cell(generate_product(15, seed=0), CellSettings(skill="medium"))
    stopped, res = train(g15, TrainingSettings(episodes=300), lambda info: info.episode < 30)
    assert res.stopped and len(res.plan_rewards) == 31
    assert trained_plan(stopped, res).kpis["episode_reward"] == pytest.approx(max(res.plan_rewards))


def test_trained_plan_is_valid_and_decided_by_rl(hdd):
    for settings in (CellSettings(), CellSettings(skill="high", variable_times=True, failures=True),
                     CellSettings(outcome_model="fuzzy", skill="acceptable")):
        cell = Cell(hdd, settings)
        trained, res = train(cell, FAST)
        plan = trained_plan(trained, res)
        assert validate_plan(plan, hdd) == []
        assert {a.decided_by for a in plan.attempts} == {"rl"}
        assert plan.training["episode_rewards"] == res.rewards_total
        assert plan.settings["exploration"] == "fuzzy" and plan.settings["episodes"] == 12


def test_save_and_load(tmp_path, hdd):
    cell = Cell(hdd, CellSettings(skill="high"))
    trained, res = train(cell, FAST)
    path = tmp_path / "agents.pt"
    trained.save(path)
    again = TrainedAgents.load(path, hdd)
    assert again.cell.settings == cell.settings and again.settings == trained.settings
    assert trained_plan(again).attempts == trained_plan(trained).attempts
    assert TrainedAgents.load(trained.to_bytes(), hdd).settings == trained.settings


def test_loading_for_another_product_is_refused(hdd):
    trained, _ = train(Cell(hdd), FAST.replace(episodes=2))
    with pytest.raises(AgentsError, match="another product"):
        TrainedAgents.load(trained.to_bytes(), load_product(DATA / "electric_meter.csv"))
    with pytest.raises(AgentsError, match="not a saved-agents file"):
        TrainedAgents.load(b"garbage", hdd)


def test_convergence_episode_definition():
    flat = [10.0] * 40
    assert convergence_episode(flat) == 1
    rising = list(np.linspace(0, 100, 30)) + [100.0] * 30
    e = convergence_episode(rising)
    assert 20 <= e <= 30
    assert convergence_episode([1.0] * 15) is None


def test_settings_round_trip_and_validation():
    s = TrainingSettings(episodes=7, exploration="random", human=DQNConfig(hidden=(16,), gamma=0.5))
    assert TrainingSettings.from_dict(s.to_dict()) == s
    with pytest.raises(ValueError, match="exploration"):
        TrainingSettings(exploration="clever")
    with pytest.raises(ValueError, match="episodes"):
        TrainingSettings(episodes=0)
    thesis = PRESETS["thesis"]
    assert (thesis.epsilon, thesis.epsilon_decay, thesis.human.gamma, thesis.human.memory_size,
            thesis.human.batch_size, thesis.human.target_sync, thesis.human.hidden) == (0.1, 0.975, 0.1, 100, 50, 50, (8, 8))


def test_works_on_precedence_products():
    p = generate_product(12, seed=3, precedence=True)
    trained, res = train(Cell(p), FAST)
    assert validate_plan(trained_plan(trained, res), p) == []


def test_cli_plan(tmp_path, capsys):
    out = tmp_path / "plan.json"
    agents = tmp_path / "a.pt"
    code = main(["plan", str(DATA / "hard_disk_drive.csv"), "--out", str(out), "--episodes", "5",
                 "--exploration", "random", "--social", "80", "--save-agents", str(agents)])
    _, err = capsys.readouterr()
    assert code == 0, err
    plan = Plan.from_json(out.read_text())
    hdd = load_product(DATA / "hard_disk_drive.csv")
    assert validate_plan(plan, hdd) == []
    assert plan.settings["weights"]["social"] == 80 and plan.settings["exploration"] == "random"
    assert TrainedAgents.load(agents, hdd).settings.episodes == 5
    assert "episode 5/5" in err


def test_cli_plan_bad_episodes(tmp_path, capsys):
    code = main(["plan", str(DATA / "hard_disk_drive.csv"), "--out", str(tmp_path / "p.json"), "--episodes", "0"])
    assert code == 2 and "episodes" in capsys.readouterr().err


def test_shaped_prior_puts_the_best_operator_at_zero_and_wasted_attempts_below_waiting():
    from hrc_core import PillarWeights
    from hrc_core.training import StateEncoder
    p = load_product(DATA / "electric_meter.csv")
    for weights in ((50, 50, 50), (100, 0, 60), (0, 100, 0)):
        cell = Cell(p, CellSettings(weights=PillarWeights(*weights)))
        enc = StateEncoder(cell, True, True)
        ep = cell.episode()
        for op in (0, 1):
            prior = enc.prior(ep, op, list(range(p.n)))
            done = [prior[i] for i in range(p.n) if cell.completes[op][i]]
            failed = [prior[i] for i in range(p.n) if not cell.completes[op][i]]
            assert max(done) <= 1e-4                     # nobody beats the best operator
            assert all(f < 0 for f in failed)            # so waiting (0) beats completing nothing
        # the best operator of each task gets exactly 0 (ties: either)
        for i in range(p.n):
            best = max(enc.prior(ep, op, [i])[i] for op in (0, 1) if cell.completes[op][i])
            assert best == pytest.approx(0.0, abs=1e-4)


def test_high_economic_weight_wastes_no_attempts_and_reaches_the_optimum():
    from hrc_core import PillarWeights
    from hrc_core.exact import solve
    from hrc_core.policies import make_policy
    p = load_product(DATA / "hard_disk_drive.csv")
    cell = Cell(p, CellSettings(weights=PillarWeights(100, 0, 60), objective="thesis"))
    trained, res = train(cell, TrainingSettings(episodes=20))
    plan = trained_plan(trained, res)
    assert all(a.outcome == "done" for a in plan.attempts)
    assert plan.kpis["episode_reward"] == pytest.approx(solve(cell, time_limit=10).reward)
    # objective cycle (alpha_c ~ 10 here): no wasted attempt either, and better than greedy
    # (not the optimum: docs/benchmarks.md has the gaps)
    cell = Cell(p, CellSettings(weights=PillarWeights(100, 0, 60)))
    plan = trained_plan(*train(cell, TrainingSettings(episodes=20)))
    assert all(a.outcome == "done" for a in plan.attempts)
    assert plan.kpis["episode_reward"] > cell.run(make_policy("greedy", cell)).total_reward


class _Recorder:
    """An agent that picks the first allowed task, waits every other time it may (the wait
    action is the last one), and records its priors and what it must remember."""

    acted: list = []
    remembered: list = []
    waits = 0

    def __init__(self, state_dim, n_actions, config, seed):
        self.n_actions = n_actions
        self.calls = 0

    def act(self, state, mask, prior=None):
        self.calls += 1
        wait = self.n_actions - 1
        a = wait if mask[wait] and self.calls % 2 else int(np.flatnonzero(mask)[0])
        _Recorder.waits += a == wait
        _Recorder.acted.append(float(prior[a]))
        return a

    def remember(self, s, a, r, s2, m2, done, next_prior=None):
        _Recorder.remembered.append(r)

    def maybe_update(self):
        return False


def _targets(cell, lookahead):
    _Recorder.acted, _Recorder.remembered, _Recorder.waits = [], [], 0
    _, res = train(cell, TrainingSettings(episodes=1, exploration="none", lookahead=lookahead, keep_best=False),
                   make_agent=_Recorder)
    _Recorder.episode_rewards = [res.rewards_human[0], res.rewards_cobot[0]]
    return list(_Recorder.remembered), list(_Recorder.acted), res.rewards_total[0]


def test_the_clock_is_charged_to_the_decisions_once():
    """Objective cycle: each decision pays half of alpha_c times the clock until its operator
    decides again, so the charges of an episode sum to its cycle cost, waits pay too, and the
    whole-episode look-ahead target plus the first prior is the objective's shaped return."""
    from hrc_core.training import StateEncoder
    cell = Cell(load_product(DATA / "electric_meter.csv"))
    one, priors, total = _targets(cell, 1)
    attempts = sum(a for a in _Recorder.episode_rewards)
    cost = attempts - total
    assert cost > 10
    # deterministic crisp model: the prior is the exact shaped reward, so what is left is the clock
    assert all(r <= 1e-6 for r in one)
    assert sum(one) == pytest.approx(-cost, abs=1e-3)
    assert sum(1 for r, p in zip(one, priors) if p == 0 and r < -1e-6) > 0    # a wait is not free
    whole, priors, total = _targets(cell, 10_000)
    assert whole[0] + priors[0] == pytest.approx(total - sum(StateEncoder(cell, True, True).baseline), abs=1e-3)


def test_lookahead_target_sums_the_teams_next_decisions():
    from hrc_core.training import StateEncoder
    cell = Cell(load_product(DATA / "electric_meter.csv"), CellSettings(objective="thesis"))
    one, priors, total = _targets(cell, 1)
    n = len(one)
    assert n > 10
    assert _Recorder.waits > 5                         # the targets cover waits too
    # in the deterministic crisp model the prior is the exact shaped reward: r_j - prior_j = 0
    assert one == pytest.approx([0.0] * n, abs=1e-4)
    # so a look-ahead target is the sum of the next decisions' rewards: whole[j] = r_{j+1} + ... + r_last
    whole, _, _ = _targets(cell, 10_000)
    rewards = priors                                   # r_j = prior_j here
    for j in range(n):
        assert whole[j] == pytest.approx(sum(rewards[j + 1:]), abs=1e-3)
    # the episode's shaped return: its reward less each component's best completion
    assert whole[0] + priors[0] == pytest.approx(total - sum(StateEncoder(cell, True, True).baseline), abs=1e-3)
    three, _, _ = _targets(cell, 3)
    assert three == pytest.approx([sum(rewards[j + 1:j + 3]) for j in range(n)], abs=1e-3)
    assert any(abs(t) > 0.5 for t in three)            # the windows are not all zero: the test can fail


def test_keep_best_keeps_the_best_plan_seen_and_only_without_uncertainty(hdd):
    cell = Cell(generate_product(15, seed=0), CellSettings(skill="medium"))
    trained, res = train(cell, TrainingSettings(episodes=40, early_stop=None))
    assert len(res.plan_rewards) == 41                 # before training, then after each episode
    plan = trained_plan(trained, res)
    assert plan.kpis["episode_reward"] == pytest.approx(max(res.plan_rewards))
    assert res.kept_episode == int(np.argmax(res.plan_rewards))
    assert res.kept_episode > 0                        # it learned something here
    # the returned agents are those of the kept episode, not the last ones: retraining for
    # exactly kept_episode episodes without keep_best gives the same weights
    again, _ = train(cell, TrainingSettings(episodes=res.kept_episode, keep_best=False))
    last, _ = train(cell, TrainingSettings(episodes=40, keep_best=False))
    for op in (0, 1):
        assert np.array_equal(trained.agents[op].snapshot()[0], again.agents[op].snapshot()[0])
    assert any(not np.array_equal(trained.agents[op].snapshot()[0], last.agents[op].snapshot()[0]) for op in (0, 1))
    _, off = train(cell, TrainingSettings(episodes=5, keep_best=False))
    assert off.plan_rewards == [] and off.kept_episode is None
    _, noisy = train(Cell(hdd, CellSettings(failures=True)), TrainingSettings.of(episodes=5, nominal_training=False,
                                                                              **OFF13))
    assert noisy.plan_rewards == [] and noisy.kept_episode is None


def test_with_uncertainty_the_agents_learn_on_the_nominal_cell(hdd):
    """nominal_training (the default before issue 13): the episodes are the nominal cell's (no failure, no time
    draw), the best plan is kept, and the agents are returned for the uncertain cell (issue 13's
    anchor and robust selection off: what nominal training did before them)."""
    cell = Cell(hdd, CellSettings(failures=True, variable_times=True))
    trained, res = train(cell, TrainingSettings.of(episodes=5, **OFF))
    assert trained.cell is cell and len(res.plan_rewards) == 6
    # the very episodes of training on the nominal cell
    again, res_nominal = train(Cell(hdd, CellSettings()), TrainingSettings(episodes=5))
    assert res.rewards_total == res_nominal.rewards_total and res.plan_rewards == res_nominal.plan_rewards
    assert np.array_equal(trained.agents[0].snapshot()[0], again.agents[0].snapshot()[0])
    plan = trained_plan(trained, res)
    assert plan.settings["failures"] and plan.settings["nominal_training"] and plan.settings["lookahead"] == 8
    assert validate_plan(plan, hdd) == []
    assert TrainingSettings.from_dict({"episodes": 3}).nominal_training is False   # saved before it existed
    assert PRESETS["thesis"].nominal_training is False


def test_learned_tool_grouping_beats_greedy_and_reaches_the_optimum():
    """Generated 15 at medium skill: the one-step policy (the untrained agents) is below greedy
    here; the look-ahead target learns to group the person's tools and reaches the optimum."""
    from hrc_core.exact import solve
    from hrc_core.policies import make_policy
    cell = Cell(generate_product(15, seed=0), CellSettings(skill="medium"))
    greedy = cell.run(make_policy("greedy", cell)).total_reward
    trained, res = train(cell, TrainingSettings())
    learned = trained_plan(trained, res).kpis["episode_reward"]
    assert res.plan_rewards[0] < greedy                # untrained: below greedy
    assert learned > greedy
    assert learned == pytest.approx(solve(cell, time_limit=10).reward)
    one_step, res1 = train(cell, TrainingSettings(lookahead=0))
    assert trained_plan(one_step, res1).kpis["episode_reward"] < learned


def test_window_sums():
    from hrc_core.training import window_sums
    r = [1.0, -2.0, 4.0, 0.5]
    assert window_sums(r, 1).tolist() == r
    assert window_sums(r, 2).tolist() == [-1.0, 2.0, 4.5, 0.5]
    assert window_sums(r, 10).tolist() == [3.5, 2.5, 4.5, 0.5]
    assert window_sums([], 3).tolist() == []


def test_settings_saved_before_lookahead_load_as_one_step():
    d = TrainingSettings().to_dict()
    del d["lookahead"], d["keep_best"]
    old = TrainingSettings.from_dict(d)
    assert old.lookahead == 0 and old.keep_best is False
    with pytest.raises(ValueError, match="lookahead"):
        TrainingSettings(lookahead=-1)


def test_default_lookahead_is_eight_and_one_step_with_uncertainty_without_anchor_or_selection():
    st = TrainingSettings()
    assert st.lookahead is None
    assert st.resolve(CellSettings()).lookahead == 8
    assert st.resolve(CellSettings(failures=True)).lookahead == 8          # anchored, robust selection
    old = st.replace(**OFF13)                                         # as before issue 13, on the uncertain cell
    assert old.resolve(CellSettings()).lookahead == 8
    assert old.resolve(CellSettings(failures=True)).lookahead == 0
    assert old.resolve(CellSettings(variable_times=True)).lookahead == 0
    nominal = st.replace(**OFF)                                       # learning on the nominal cell: its look-ahead
    assert nominal.resolve(CellSettings(failures=True)).lookahead == 8
    assert nominal.resolve(CellSettings(failures=True)).learns_on == CellSettings()
    assert st.replace(validation=0).resolve(CellSettings(failures=True)).lookahead == 8
    assert st.replace(anchor=False).resolve(CellSettings(failures=True)).lookahead == 8
    assert st.replace(lookahead=3).resolve(CellSettings(failures=True)).lookahead == 3
    assert PRESETS["thesis"].resolve(CellSettings()).lookahead == 0


def test_training_runs_numpys_blas_on_one_thread_at_1000_components():
    """At 1,000 components the first layer's products are where OpenBLAS would start its threads."""
    from threadpoolctl import threadpool_info, threadpool_limits
    seen = []
    cell = Cell(generate_product(1000, seed=0))
    with threadpool_limits(limits=2, user_api="blas"):     # as a fresh process on 2 cores; put back after
        train(cell, TrainingSettings(episodes=1, keep_best=False, exploration="none"),
              lambda info: seen.append({i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"}))
    assert seen == [{1}]


def test_flat_rewards():
    assert flat_rewards([5.0] * 10, 10)
    assert not flat_rewards([5.0] * 9, 10)                       # fewer than the window
    assert flat_rewards([0, 0, 0, 0, 100.5, 100.0, 100.0, 100.0], 4)   # only the last window counts
    assert not flat_rewards([100.0, 100.0, 103.0, 103.0], 4)      # 3 is outside max(2 % of 103, 1)
    assert flat_rewards([100.0, 100.0, 101.5, 101.5], 4)          # 1.5 is inside 2.03
    assert not flat_rewards([1.0, 1.0], 1)


def test_early_stop_cuts_the_run_short_and_keeps_the_best_plan(hdd):
    cell = Cell(generate_product(15, seed=0), CellSettings(skill="medium"))
    full_agents, full = train(cell, TrainingSettings(episodes=120, early_stop=None))
    trained, res = train(cell, TrainingSettings(episodes=120, early_stop=8))
    k = res.early_stop_episode
    assert k is not None and k < 120 and len(res.rewards_total) == k and not res.stopped
    # an early stop only cuts the same seeded run short
    assert res.rewards_total == full.rewards_total[:k] and res.plan_rewards == full.plan_rewards[:k + 1]
    assert k - res.kept_episode >= 8 and flat_rewards(res.rewards_total, 8)
    assert all(k2 - int(np.argmax(full.plan_rewards[:k2 + 1])) < 8 or not flat_rewards(full.rewards_total[:k2], 8)
               for k2 in range(1, k))                            # and it stops at the first episode it may
    plan = trained_plan(trained, res)
    assert plan.kpis["episode_reward"] == pytest.approx(max(res.plan_rewards))
    assert plan.training["early_stop_episode"] == k and plan.settings["early_stop"] == 8
    # off when the agents learn on an uncertain cell (no plan to judge by) and with early_stop=None;
    # on when they learn on its nominal cell (nominal_training, the default)
    noisy_cell = Cell(hdd, CellSettings(failures=True))
    _, noisy = train(noisy_cell, TrainingSettings.of(episodes=30, early_stop=2, nominal_training=False, **OFF13))
    assert noisy.early_stop_episode is None and len(noisy.rewards_total) == 30
    _, nominal = train(noisy_cell, TrainingSettings.of(episodes=30, early_stop=2, **OFF))
    assert nominal.early_stop_episode is not None and len(nominal.rewards_total) == nominal.early_stop_episode < 30
    assert full.early_stop_episode is None and len(full.rewards_total) == 120


def test_early_stop_setting_is_validated_and_old_files_played_every_episode():
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="early_stop"):
            TrainingSettings(early_stop=bad)
    d = TrainingSettings().to_dict()
    assert TrainingSettings.from_dict(d).early_stop == TrainingSettings().early_stop
    del d["early_stop"]
    assert TrainingSettings.from_dict(d).early_stop is None
    assert TrainingSettings().resolve(CellSettings(variable_times=True)).early_stop is None   # the cell learned on
    assert PRESETS["thesis"].resolve(CellSettings()).early_stop is None      # the thesis keeps no best plan


def test_the_precomputed_prior_is_cell_expected_reward_less_the_baseline():
    from hrc_core.training import StateEncoder
    cell = Cell(generate_product(60, seed=3, tools=4), CellSettings(skill="acceptable"))
    enc = StateEncoder(cell, tool_state=True, wait_action=True)
    checked = set()

    def policy(ep, op, cands):
        want = np.zeros(enc.n_actions, np.float32)
        for i in cands:
            want[i] = cell.expected_reward(ep, op, i) - (enc.baseline[i] if cell.completes[op][i] else 0.0)
        assert np.array_equal(enc.prior(ep, op, cands), want)
        checked.add((op, ep.last_tool is None))
        return cands[len(ep.attempts) % len(cands)], "random"

    cell.run(policy, seed=0)
    assert {(0, True), (0, False)} <= checked and any(op == 1 for op, _ in checked)   # both tool cases, both agents


# ---------------------------------------------------------------- issue 13: training for the uncertain cell
ROBUST = TrainingSettings.of(episodes=12, nominal_training=False, lookahead=8, validation=6, validation_every=3,
                          anchor=True, anchor_bonus=20.0, failure_prior=True)


def _uncertain(product):
    return Cell(product, CellSettings(variable_times=True, failures=True))


def _weights(trained):
    return [a.snapshot()[0] for a in trained.agents]


def test_uncertain_training_twice_with_one_seed_gives_the_same_agents_and_plan(hdd):
    cell = _uncertain(hdd)
    (a1, r1), (a2, r2) = (train(cell, ROBUST.replace(seed=3)) for _ in range(2))
    assert r1.validation_rewards == r2.validation_rewards and r1.kept_episode == r2.kept_episode
    assert all(np.array_equal(w1, w2) for w1, w2 in zip(_weights(a1), _weights(a2)))
    assert _same_but_wall(trained_plan(a1, r1), trained_plan(a2, r2))
    (b, rb) = train(cell, ROBUST.replace(seed=4))
    assert rb.rewards_total != r1.rewards_total             # the seed matters: the test can fail


@pytest.mark.parametrize("nominal,margin", [(False, 0.0), (True, 0.0), (False, 2.0)])
def test_robust_selection_never_keeps_a_snapshot_below_the_untrained_agents(hdd, nominal, margin):
    from hrc_core.agents import DQNAgent
    from hrc_core.training import RobustKeepBest, StateEncoder
    cell = _uncertain(hdd)
    st = TrainingSettings.of(episodes=20, nominal_training=nominal, lookahead=8, validation=8, validation_every=4,
                          validation_margin=margin, validation_confirm=0, early_stop=None, anchor=False)
    trained, res = train(cell, st)
    episodes = [e for e, _ in res.validation_rewards]
    assert episodes[0] == 0 and len(episodes) >= 3 and episodes == sorted(set(episodes))
    assert all(e % 4 == 0 for e in episodes) or nominal      # on the nominal cell also when its plan changes
    scores = dict(res.validation_rewards)
    assert res.kept_episode in scores and scores[res.kept_episode] >= scores[0]
    if margin == 0:
        assert scores[res.kept_episode] == max(scores.values())
    # the agents returned are the kept snapshot: scoring them again on the same seeds gives its score
    judge = RobustKeepBest(cell, 8, 4)
    assert judge.score(trained) == pytest.approx(scores[res.kept_episode])
    # and episode 0's score is the untrained agents' (built as train() builds them)
    enc = StateEncoder(cell, st.tool_state, st.wait_action)
    untrained = TrainedAgents(cell, st, DQNAgent(enc.dims[0], enc.n_actions, st.human, seed=0),
                              DQNAgent(enc.dims[1], enc.n_actions, st.cobot, seed=1))
    assert judge.score(untrained) == pytest.approx(scores[0])
    plan = trained_plan(trained, res)
    assert plan.settings["validation"] == 8 and plan.training["validation_rewards"][0][0] == 0


class _Snap:
    """A stand-in agent whose snapshot is the label of the candidate it is playing."""
    def __init__(self, box):
        self.box, self.restored = box, None

    def snapshot(self):
        return self.box[0]

    def restore(self, snap):
        self.box[0] = self.restored = snap


def test_a_candidate_is_kept_only_when_fresh_confirmation_seeds_agree(hdd):
    """Validation episodes pick a candidate; the confirmation episodes, never used to pick, must
    agree before it replaces the kept one (validation_confirm), else the winner's curse of picking
    among many snapshots on one set of seeds reaches the agents returned."""
    from types import SimpleNamespace
    from hrc_core.training import CONFIRM_SEED0, VALIDATION_SEED0, RobustKeepBest
    # what each candidate earns on the validation seeds and on the confirmation seeds
    earns = {"A": (1.0, 1.0), "B": (2.0, 0.5), "C": (2.5, 2.0), "D": (3.0, 2.0)}
    kept = {}
    for confirm in (0, 3):
        box = ["A"]
        trained = SimpleNamespace(agents=(_Snap(box), _Snap(box)))
        judge = RobustKeepBest(_uncertain(hdd), 4, 1, confirm=confirm)
        assert list(judge.confirm_seeds) == list(range(CONFIRM_SEED0, CONFIRM_SEED0 + confirm))
        assert set(judge.confirm_seeds).isdisjoint(range(VALIDATION_SEED0, VALIDATION_SEED0 + 100_000))

        def rewards(_t, seeds=None, _j=judge, _b=box):
            val, conf = earns[_b[0]]
            rng = np.random.default_rng(len(_b[0]))
            base = val if seeds is None else conf
            return base + 0.01 * rng.standard_normal(len(_j.seeds if seeds is None else seeds))
        judge.rewards = rewards
        res = TrainingResult()
        history = []
        for episode, name in enumerate("ABCD"):
            box[0] = name
            judge._evaluate(trained, res, episode)
            history.append(res.kept_episode)
        judge.on_training_end(trained, res)
        kept[confirm] = (history, trained.agents[0].restored)
    # without confirmation B replaces A on its validation score alone, and D replaces C
    assert kept[0] == ([0, 1, 2, 3], "D")
    # with it B is refused (worse on the fresh seeds); C is kept; D ties C there and is refused
    assert kept[3] == ([0, 0, 2, 2], "C")


def test_robust_selection_with_confirmation_never_returns_agents_below_the_untrained_ones_there(hdd):
    from hrc_core.training import CONFIRM_SEED0, RobustKeepBest
    cell = _uncertain(hdd)
    st = TrainingSettings.of(episodes=30, validation=6, validation_every=3, validation_margin=0.0,
                          validation_confirm=12, early_stop=None)
    trained, res = train(cell, st)
    judge = RobustKeepBest(cell, 6, 3, confirm=12)
    scores = dict(res.validation_rewards)
    assert judge.score(trained) == pytest.approx(scores[res.kept_episode])
    fresh = judge.rewards(trained, judge.confirm_seeds)
    from hrc_core.agents import DQNAgent
    from hrc_core.training import StateEncoder
    enc = StateEncoder(cell, st.tool_state, st.wait_action)      # the agents as train() builds them
    untrained = TrainedAgents(cell, st, DQNAgent(enc.dims[0], enc.n_actions, st.human, seed=0),
                              DQNAgent(enc.dims[1], enc.n_actions, st.cobot, seed=1))
    assert np.mean(fresh) >= np.mean(judge.rewards(untrained, range(CONFIRM_SEED0, CONFIRM_SEED0 + 12))) - 1e-9
    assert trained_plan(trained, res).settings["validation_confirm"] == 12


def test_a_stop_request_ends_robust_selections_scoring_at_once(hdd):
    """Scoring plays up to validation + 2 x validation_confirm episodes between two training episodes;
    should_stop cuts it short, so that a Stop in the dashboard is not held up by it."""
    from hrc_core.agents import DQNAgent
    from hrc_core.training import STOP_CHECK_EPISODES, RobustKeepBest, StateEncoder

    class Counting(Cell):
        runs = 0

        def run(self, *a, **k):
            Counting.runs += 1
            return super().run(*a, **k)
    cell = Counting(hdd, CellSettings(variable_times=True, failures=True))
    st = TrainingSettings.of(anchor=False)
    enc = StateEncoder(cell, st.tool_state, st.wait_action)
    trained = TrainedAgents(cell, st, DQNAgent(enc.dims[0], enc.n_actions, st.human, seed=0),
                            DQNAgent(enc.dims[1], enc.n_actions, st.cobot, seed=1))
    stop = [False]
    judge = RobustKeepBest(cell, 50, 1, margin=0.0, confirm=1000, should_stop=lambda: stop[0])
    res = TrainingResult()
    judge._evaluate(trained, res, 0)            # the first scoring is never cut: something must be kept
    assert Counting.runs == 50 and res.kept_episode == 0
    before = [a.snapshot()[0].copy() for a in trained.agents]
    for agent in trained.agents:                # another snapshot, which would go on to the 1000 episodes
        agent.restore((agent.snapshot()[0] + 0.01, agent.snapshot()[1]))
    stop[0] = True
    judge._evaluate(trained, res, 1)
    assert Counting.runs == 50 and res.kept_episode == 0 and len(res.validation_rewards) == 1
    judge.kept_rewards = judge.kept_rewards - 1000.0     # so that the candidate passes the validation episodes
    calls = []
    # checks at validation episodes 0, 20, 40, then the kept snapshot's confirmation episodes 0, 20, 40: stop there
    judge.should_stop = lambda: calls.append(1) or len(calls) > 5
    judge._evaluate(trained, res, 2)
    assert res.kept_episode == 0 and Counting.runs == 50 + 50 + 2 * STOP_CHECK_EPISODES
    assert not np.array_equal(trained.agents[0].snapshot()[0], before[0])   # the candidate's weights are back
    judge.should_stop = lambda: False                    # not stopped: the candidate is judged on all 1000
    judge._evaluate(trained, res, 3)
    assert Counting.runs == 50 + 50 + 2 * STOP_CHECK_EPISODES + 50 + 1000 + 1000
    # and train() passes it on: a run asked to stop ends after the episode in hand
    _, r = train(_uncertain(hdd), TrainingSettings.of(episodes=50, validation=20, validation_every=1, early_stop=None),
                 on_progress=lambda info: info.episode < 3, should_stop=lambda: True)
    assert r.stopped and len(r.rewards_total) == 3 and [e for e, _ in r.validation_rewards] == [0]


def test_robust_selection_is_off_without_uncertainty_and_in_old_files(hdd):
    st = TrainingSettings.of(validation=5)
    assert st.resolve(CellSettings(failures=True)).robust and not st.resolve(CellSettings()).robust
    _, res = train(Cell(hdd), st.replace(episodes=5))
    assert res.validation_rewards == [] and "validation_rewards" not in res.to_dict()
    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="validation"):
            TrainingSettings.of(validation=bad)
    with pytest.raises(ValueError, match="validation_every"):
        TrainingSettings.of(validation_every=0)
    with pytest.raises(ValueError, match="anchor_bonus"):
        TrainingSettings.of(anchor_bonus=-1.0)
    with pytest.raises(ValueError, match="validation_margin"):
        TrainingSettings.of(validation_margin=-1.0)
    for bad in (-1, 1.5, True, 100_001):
        with pytest.raises(ValueError, match="validation_confirm must"):
            TrainingSettings.of(validation_confirm=bad)
    for bad in (-0.5, True, "1"):
        with pytest.raises(ValueError, match="validation_confirm_margin"):
            TrainingSettings.of(validation_confirm_margin=bad)


def test_settings_saved_before_issue_13_give_the_training_they_were_trained_with(hdd):
    d = TrainingSettings(episodes=6).to_dict()
    for k in ("validation", "validation_every", "validation_margin", "failure_prior", "anchor", "anchor_bonus",
              "anchor_plan_first"):
        d.pop(k)
    old = TrainingSettings.from_dict(d)
    assert old.selection.episodes == 0 and old.failure_prior is False and old.anchoring.enabled is False
    assert not old.anchoring.plan_first
    before = TrainingSettings.of(episodes=6, **{k: d[k] for k in ("nominal_training", "lookahead", "keep_best",
                                                                "early_stop")}, **OFF13)
    cell = _uncertain(hdd)
    (a1, r1), (a2, r2) = train(cell, old), train(cell, before)
    assert r1.to_dict() | {"wall_seconds": 0} == r2.to_dict() | {"wall_seconds": 0}
    assert _same_but_wall(trained_plan(a1, r1), trained_plan(a2, r2))
    assert a1.anchor is None and r1.validation_rewards == []
    round_trip = TrainingSettings.from_dict(ROBUST.to_dict())
    assert round_trip == ROBUST


def test_the_thesis_preset_is_unchanged():
    assert PRESETS["thesis"] == TrainingSettings.of(tool_state=False, reward_prior=False, wait_action=False,
                                                 lookahead=0, keep_best=False, nominal_training=False,
                                                 human=DQNConfig.thesis(), cobot=DQNConfig.thesis(),
                                                 update_scale=None, **OFF13)   # one update a decision at any size
    cs = CellSettings(variable_times=True, failures=True)
    th = PRESETS["thesis"]
    used = th.resolve(cs)
    assert not used.robust and not used.anchored and used.learns_on == cs and used.lookahead == 0


@pytest.mark.parametrize("skill", ["medium", "high"])
def test_deterministic_cells_train_bit_for_bit_as_before(skill):
    """The default settings on a cell without uncertainty train exactly as with issue 13's settings
    switched off (the training of main before them)."""
    cell = Cell(generate_product(15, seed=1), CellSettings(skill=skill))
    st = TrainingSettings(episodes=40)
    (a1, r1), (a2, r2) = train(cell, st), train(cell, st.replace(**OFF))
    assert r1.rewards_total == r2.rewards_total and r1.plan_rewards == r2.plan_rewards
    assert all(np.array_equal(w1, w2) for w1, w2 in zip(_weights(a1), _weights(a2)))
    assert _same_but_wall(trained_plan(a1, r1), trained_plan(a2, r2))
    assert a1.anchor is None and len(r1.plan_rewards) > 1
    # and with every issue-13 setting on (they apply only with uncertainty)
    a3, r3 = train(cell, st.replace(validation=5, failure_prior=True, anchor=True, nominal_training=False))
    assert r3.rewards_total == r1.rewards_total and _same_but_wall(trained_plan(a3, r3), trained_plan(a1, r1))


def test_plan_anchor_with_a_dominant_bonus_plays_repair(hdd):
    """The anchor is repair without its state: with a bonus no value can beat, the untrained anchored
    agents play exactly the episodes of hrc_core.policies.repair_policy."""
    from hrc_core.policies import repair_policy
    cell = _uncertain(hdd)
    agents = train(cell, TrainingSettings.of(episodes=1, anchor=True, anchor_bonus=1e5, validation=3))[0]
    rp = repair_policy(cell)
    failed = 0
    for k in range(30):
        rp.reset()
        want = cell.run(rp, seed=500 + k)
        got = cell.run(agents.policy, seed=500 + k)
        assert [(a.operator, a.task, a.start, a.outcome) for a in got.attempts] == \
               [(a.operator, a.task, a.start, a.outcome) for a in want.attempts]
        failed += any(a.outcome == "failed" for a in want.attempts)
    assert failed > 0                                          # the repair rule was exercised
    no_bonus = train(cell, TrainingSettings.of(episodes=1, anchor=True, anchor_bonus=0.0, validation=0))[0]
    plain = train(cell, TrainingSettings.of(episodes=1, anchor=False, validation=0))[0]
    assert [a.task for a in cell.run(no_bonus.policy, seed=1).attempts] == \
           [a.task for a in cell.run(plain.policy, seed=1).attempts]


def test_anchored_agents_save_their_anchor(tmp_path, hdd):
    cell = _uncertain(hdd)
    trained, res = train(cell, ROBUST)
    assert trained.anchor is not None
    path = tmp_path / "a.pt"
    trained.save(path)
    back = TrainedAgents.load(path, hdd)
    assert back.anchor.lists == trained.anchor.lists and back.anchor_bonus == trained.anchor_bonus
    run_cell = Cell(hdd)                                   # a run's own cell (here: the nominal one)
    onto = TrainedAgents.load(path, hdd, run_cell)         # loaded once, on it, with everything saved
    assert onto.cell is run_cell and onto.anchor.lists == trained.anchor.lists
    assert onto.anchor_bonus == trained.anchor_bonus
    for k in range(5):
        assert [a.task for a in cell.run(back.policy, seed=k).attempts] == \
               [a.task for a in cell.run(trained.policy, seed=k).attempts]


def test_failure_prior_lowers_the_risky_cobot_tasks_and_nothing_without_uncertainty():
    from scipy.special import betainc
    from hrc_core.training import StateEncoder
    product = load_product(DATA / "electric_meter.csv")
    nominal = StateEncoder(Cell(product), True, True, failure_prior=True)
    plain = StateEncoder(Cell(product), True, True)
    assert all(np.array_equal(a, b) for a, b in zip(nominal._prior_same, plain._prior_same))
    cell = Cell(product, CellSettings(failures=True))
    enc, base = StateEncoder(cell, True, True, failure_prior=True), StateEncoder(cell, True, True)
    st = cell.settings
    p = [1 - betainc(st.failure_a, st.failure_b, min(1.0, st.failure_theta * cell.cobot_feasibility[i]
                                                      / cell.difficulty[i])) for i in range(cell.n)]
    both = [i for i in range(cell.n) if cell.completes[0][i] and cell.completes[1][i]]
    risky = [i for i in both if p[i] > 0.05]
    assert risky and min(p[i] for i in both) < 0.05
    # what giving the task to the cobot is worth against the person, with and without the risk
    drop = {i: (base._prior_same[1][i] - base._prior_same[0][i]) - (enc._prior_same[1][i] - enc._prior_same[0][i])
            for i in both}
    for i in both:     # the risk's cost: p · (what the cobot's completion was worth over the person's + 10 + clock)
        r_c = cell.completed_reward(1, i, cell.nominal_duration(1, i))
        r_h = cell.completed_reward(0, i, cell.nominal_duration(0, i))
        want = p[i] * (r_c - r_h + 10 + cell.cycle_cost(cell.nominal_duration(1, i)) / 2)
        assert drop[i] == pytest.approx(want, abs=1e-4)
    assert sum(drop[i] > 0.5 for i in risky) >= len(risky) / 2
    assert max(max(enc._prior_same[0][both]), max(enc._prior_same[1][both])) <= 1e-5   # the best sees 0


@pytest.mark.parametrize("name,bonus", [("hard_disk_drive.csv", 0.0), ("electric_meter.csv", 20.0)])
def test_robust_selection_plays_the_plan_exactly_unless_the_bonus_beats_it(name, bonus):
    """With an anchor, the untrained agents are scored with the plan played exactly (repair) first;
    the setting's bonus is kept only when it beats that by the margin, and nothing kept scores below it."""
    from hrc_core.policies import repair_policy
    from hrc_core.training import PLAN_BONUS
    cell = _uncertain(load_product(DATA / name))
    trained, res = train(cell, TrainingSettings.of(episodes=6, validation=20, validation_every=3, anchor_bonus=bonus,
                                                validation_margin=0.0, anchor_plan_first=True))
    rp = repair_policy(cell)
    plan = []
    for k in range(20):
        rp.reset()
        plan.append(cell.run(rp, seed=2**32 + k).total_reward)
    assert res.anchor_scores[PLAN_BONUS] == pytest.approx(np.mean(plan))
    scores = dict(res.validation_rewards)
    assert scores[res.kept_episode] >= res.anchor_scores[PLAN_BONUS]
    if trained.anchor_bonus == PLAN_BONUS:
        assert len(res.rewards_total) == 1 and scores[0] == pytest.approx(np.mean(plan))
    else:
        assert trained.anchor_bonus == bonus and scores[0] > np.mean(plan)
    assert trained_plan(trained, res).settings["anchor_bonus"] == trained.anchor_bonus


def test_plan_anchor_moves_failed_tasks_as_repair_does():
    """A task the cobot failed goes to the front of the person's list, or, where only the cobot can do
    it, to the front of the cobot's (the repair of main's d12dd9f; generated 100 has such a task)."""
    from hrc_core.cell import Attempt
    from hrc_core.training import PlanAnchor
    cell = Cell(generate_product(100, seed=0), CellSettings(failures=True))
    only_cobot = [i for i in range(cell.n) if cell.completes[1][i] and not cell.completes[0][i]]
    both = [i for i in range(cell.n) if cell.completes[1][i] and cell.completes[0][i]]
    assert only_cobot and len(both) >= 3
    c, b = only_cobot[0], both[:3]
    anchor = PlanAnchor({0: [b[0]], 1: [b[1], b[2], c]})
    ep = cell.episode(0)
    assert anchor.current_lists(ep) == {0: [b[0]], 1: [b[1], b[2], c]}
    ep.attempts.append(Attempt(b[2], 1, 0.0, 1.0, False, "failed", 0.0, -10.0, False, "rl"))
    ep.attempts.append(Attempt(c, 1, 1.0, 2.0, False, "failed", 0.0, -10.0, False, "rl"))
    assert anchor.current_lists(ep) == {0: [b[2], b[0]], 1: [c, b[1]]}


def test_anchored_agents_q_values_are_what_the_policy_chooses_by(hdd):
    """Live dispatch ranks its reasons by q_values: for anchored agents they hold the bonus too."""
    cell = _uncertain(hdd)
    trained, _ = train(cell, TrainingSettings.of(episodes=2, validation=0))
    assert trained.anchor is not None
    seen = []

    def policy(ep, op, cands):
        choice = trained.policy(ep, op, cands)
        q = trained.q_values(ep, op, cands)
        allowed = list(cands) + ([trained.encoder.wait] if trained.encoder.can_wait(ep, op) else [])
        best = max(allowed, key=lambda a: (q[a], -a))
        assert (None if best == trained.encoder.wait else best) == (None if choice is None else choice[0])
        seen.append(trained.anchor.choice(ep, op, cands))
        return choice

    cell.run(policy, seed=3)
    assert any(s is not None for s in seen)


def test_update_stride_grows_with_the_product_and_leaves_small_products_alone():
    st = TrainingSettings()
    assert [st.update_stride(n) for n in (15, 100, 101, 200, 1000, 2000)] == [1, 1, 2, 2, 10, 20]
    assert TrainingSettings(update_scale=None).update_stride(2000) == 1
    assert PRESETS["thesis"].update_stride(2000) == 1
    assert st.agent_config("human", 100) is st.human
    assert st.agent_config("cobot", 1000).train_every == 10 * st.cobot.train_every
    with pytest.raises(ValueError, match="update_scale"):
        TrainingSettings(update_scale=0)


def test_the_update_stride_is_the_configs_train_every_and_nothing_else():
    """Training a 130-component product with the stride gives the same plan as training it
    without the stride and with train_every 2 in both configs; with one update a decision it differs
    in the updates made."""
    from dataclasses import replace
    cell = Cell(generate_product(130, 3))
    st = TrainingSettings(episodes=3, early_stop=None)
    a, ra = train(cell, st)
    b, rb = train(cell, st.replace(update_scale=None, human=replace(st.human, train_every=2),
                                   cobot=replace(st.cobot, train_every=2)))
    c, rc = train(cell, st.replace(update_scale=None))
    assert ra.rewards_total == rb.rewards_total
    assert trained_plan(a, ra).attempts == trained_plan(b, rb).attempts
    assert a.agents[0].n_updates < c.agents[0].n_updates
    assert trained_plan(a, ra).settings["update_stride"] == 2


def test_saved_settings_without_the_stride_train_with_one_update_a_decision():
    d = TrainingSettings().to_dict()
    assert d["update_scale"] == 100
    d.pop("update_scale")
    assert TrainingSettings.from_dict(d).update_stride(1000) == 1
