"""hrc_core.dashboard.kpi_display: KPI cards, their rows and the side-by-side KPI table."""
from __future__ import annotations

from hrc_core.dashboard import kpi_info
from hrc_core.dashboard.kpi_display import kpi_cards, kpi_table


def test_kpi_cards_and_table():
    cards = kpi_cards({"makespan": 40.0, "quality": 200.0}, {"makespan": 50.0, "quality": 190.0})
    assert [(c.label, c.value, c.delta, c.delta_color) for c in cards] == [
        ("Makespan (time units)", "40", "-10", "inverse"), ("Quality (points)", "200", "+10", "normal")]
    assert all(c.help and "§" not in c.help for c in cards)
    t = kpi_table({"a": {"makespan": 1.5}, "b": {"makespan": 2}}, seconds=True)
    assert list(t.columns) == ["KPI", "unit", "better", "a", "b"]
    assert t.iloc[0].tolist() == ["Makespan", "s", "lower", "1.5", "2"]


def test_kpis_show_makespan_and_idle_first_and_any_key_a_plan_has():
    kpis = {"episode_reward": 3.0, "quality": 1, "cobot_idle": 4, "makespan": 9, "human_idle": 2,
            "cycle_cost": 9.0, "something_new": 1}
    cards = kpi_cards(kpis, seconds=True)
    assert [c.key for c in cards][:3] == ["makespan", "human_idle", "cobot_idle"]
    assert (cards[0].label, cards[0].value, cards[1].label) == ("Makespan (s)", "9", "Person idle (s)")
    assert [c.key for c in cards][-1] == "something_new" and cards[-1].label == "Something new"
    from hrc_core.dashboard.kpi_info import KPIS
    assert all(k.help and "§" not in k.help and "α" not in k.help for k in KPIS)
    no_rewards = kpi_table({"a": kpis}, rewards=False)
    assert "Reward" not in set(no_rewards["KPI"]) and "Cycle cost" not in set(no_rewards["KPI"])


def test_a_card_never_needs_more_than_a_row_of_four_has_room_for():
    # at 1400 px a card of a row of four has room for about 26 characters of label and 8 of value; the cards
    # said "153 po…", "3 chan…", "-22,18…", a Trade-offs point "Ma…" (tests/test_browser_pages.py reads them)
    kpis = {k.key: -123456.789 for k in kpi_info.KPIS}
    kpis.update(makespan=1375.25, human_idle=99.5, cobot_idle=-22184.31, tool_changes=1)
    for seconds in (True, False):
        for card in kpi_cards(kpis, kpis, seconds=seconds):
            assert len(card.label) <= 24 and len(card.value) <= 8, (card.label, card.value)
    cards = {c.key: c for c in kpi_cards(kpis, seconds=True)}
    assert cards["makespan"].value == "1,375" and cards["cobot_idle"].value == "-22,184"
    assert cards["human_idle"].value == "99.5" and cards["tool_changes"].label == "Tool changes"
    assert cards["human_hazardous"].label == "Hazardous tasks" and "Person's hazardous tasks" in cards[
        "human_hazardous"].help
    assert cards["episode_reward"].label == "Reward (points)"


def test_counts_say_one_task_and_two_tasks():
    assert kpi_info.count(1, "tasks") == "1 task" and kpi_info.count(2, "tasks") == "2 tasks"
    assert kpi_info.count(1.0, "attempts") == "1 attempt" and kpi_info.count(0, "problems") == "0 problems"
    assert kpi_info.count(1, "time units") == "1 time unit" and kpi_info.count(1500, "rows") == "1,500 rows"
