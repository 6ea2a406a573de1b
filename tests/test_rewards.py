"""Rewards (eqs. 7.10, 7.11) and the pillar-weight mapping (SPEC §2.4, §2.5)."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core import Cell, CellSettings, PillarWeights, alphas_from_weights, load_product
from hrc_core.plan import episode_plan
from hrc_core.policies import make_policy
from hrc_core.rewards import cobot_reward, cycle_cost, human_reward


@pytest.mark.parametrize("w", [0.5, 10, 50, 100])
def test_equal_weights_give_every_alpha_one(w):
    al = alphas_from_weights(PillarWeights(w, w, w))
    assert all(v == pytest.approx(1.0) for v in al.to_dict().values())


def test_pillars_drive_their_alphas():
    al = alphas_from_weights(PillarWeights(economic=100, social=0, environmental=50))
    assert al.t == al.tool > 1 == al.q == al.e > al.H == al.E
    assert al.p == 1.0


def test_fifty_points_is_a_factor_fifty():
    al = alphas_from_weights(PillarWeights(50, 100, 50))
    assert al.H / al.t == pytest.approx(50.0)


def test_social_alpha_grows_with_social_importance():
    hs = [alphas_from_weights(PillarWeights(50, s, 50)).H for s in range(0, 101, 10)]
    assert hs == sorted(hs) and hs[-1] / hs[0] > 100


@pytest.mark.parametrize("bad", [(-1, 50, 50), (50, 101, 50), (0, 0, 0), (float("nan"), 1, 1)])
def test_bad_weights_refused(bad):
    with pytest.raises(ValueError):
        PillarWeights(*bad)


def test_reward_formulas():
    al = alphas_from_weights(PillarWeights())
    assert human_reward(al, 7, 2, 1, 0.5, True, 10) == pytest.approx(7 - 2 - 1 - 0.5 - 1 + 10)
    assert cobot_reward(al, 10, 1, 10) == pytest.approx(10 - 1 - 1 + 10)
    assert cycle_cost(al, 53) == 53 and cycle_cost(al, 40, time_unit=20) == 2


def test_the_cell_charges_the_formulas_of_rewards_py():
    """One home for the reward rule: every attempt of an episode earns what rewards.py says,
    and the episode pays rewards.cycle_cost of its makespan."""
    cell = Cell(load_product(DATA / "electric_meter.csv"), CellSettings(weights=PillarWeights(70, 20, 40)))
    ep = cell.run(make_policy("greedy", cell))
    al, comps = cell.alphas, cell.product.components
    for a in ep.attempts:
        t = (a.end - a.start) / cell.time_unit
        if not a.completed:
            continue
        if a.operator == 0:
            want = human_reward(al, a.quality, t, comps[a.task].hazardous, comps[a.task].ergonomic_risk,
                                a.tool_change, cell.role[0][a.task])
        else:
            want = cobot_reward(al, a.quality, t, cell.role[1][a.task])
        assert a.reward == pytest.approx(want)
    assert ep.cycle_cost == pytest.approx(cycle_cost(al, ep.makespan, cell.time_unit)) and al.c > 1
    assert ep.total_reward == pytest.approx(sum(a.reward for a in ep.attempts) - ep.cycle_cost)


@pytest.mark.parametrize("policy", ["greedy", "fuzzy"])
def test_raising_social_never_raises_exposure(policy):
    for name in ("electric_meter", "hard_disk_drive"):
        p = load_product(DATA / f"{name}.csv")
        exposure = []
        for social in (0, 50, 100):
            cell = Cell(p, CellSettings(weights=PillarWeights(50, social, 50)))
            k = episode_plan(cell.run(make_policy(policy, cell))).kpis
            exposure.append(k["human_hazardous"] + k["human_ergonomic"])
        assert exposure == sorted(exposure, reverse=True), (name, exposure)


def test_raising_social_lowers_exposure_on_the_electric_meter():
    p = load_product(DATA / "electric_meter.csv")
    ks = []
    for social in (0, 100):
        cell = Cell(p, CellSettings(weights=PillarWeights(50, social, 50)))
        ks.append(episode_plan(cell.run(make_policy("greedy", cell))).kpis)
    assert ks[1]["human_hazardous"] + ks[1]["human_ergonomic"] < ks[0]["human_hazardous"] + ks[0]["human_ergonomic"]
