"""hrc_core.dashboard.kpi_info: the one home of the KPIs' labels, units, help and order."""
from __future__ import annotations

from hrc_core.dashboard import kpi_info, plots, study_plots


def test_every_kpi_is_known_once_and_every_study_kpi_is_known():
    keys = [k.key for k in kpi_info.KPIS]
    assert len(keys) == len(set(keys)) and all(k.help and k.better in (-1, 1) for k in kpi_info.KPIS)
    assert set(kpi_info.STUDY_KEYS) <= set(keys) and set(kpi_info.REWARD_KEYS) <= set(keys)


def test_order_unknown_keys_and_words_in_a_sentence():
    assert kpi_info.keys_of({"quality": 1, "zeta": 2}, {"makespan": 3}) == ["makespan", "quality", "zeta"]
    assert kpi_info.info("zeta").label == "Zeta" and kpi_info.info("zeta").better == 0
    assert kpi_info.in_sentence(kpi_info.info("human_exposure")) == "person's exposure"
    assert kpi_info.unit_text(kpi_info.info("makespan"), seconds=True) == "s"


def test_the_figures_keep_no_copy_of_the_vocabulary():
    assert not hasattr(plots, "KPI_LABELS") and not hasattr(plots, "KPI_BETTER")
    assert study_plots.KPI_COLUMNS == {f"kpi.{k}": kpi_info.in_sentence(kpi_info.info(k))
                                       for k in kpi_info.STUDY_KEYS}
