"""The Trade-offs figures: Pareto front, ternary plot, Pareto panels, PNG/SVG export."""
from __future__ import annotations

import shutil

import pandas as pd
import pytest

from hrc_core.dashboard.study_plots import (IMAGE_FORMATS, figure_image, pareto_figure, pareto_mask, ternary_figure)


def table():
    # row: makespan, exposure, cobot, quality
    rows = [("a", 10, 2, 5, 100, [100, 0, 0]),   # fastest
            ("b", 12, 0, 5, 100, [0, 100, 0]),   # safest
            ("c", 12, 2, 5, 100, [0, 0, 100]),   # dominated by a and by b
            ("d", 14, 1, 3, 120, [50, 50, 0]),   # least energy, best quality
            ("e", 14, 1, 3, 110, [0, 50, 50])]   # dominated by d (quality)
    return pd.DataFrame([{"row_key": k, "seed": 0, "kpi.makespan": m, "kpi.human_exposure": x,
                          "kpi.cobot_tasks": c, "kpi.quality": q, "settings.weights.economic": w[0],
                          "settings.weights.social": w[1], "settings.weights.environmental": w[2]}
                         for k, m, x, c, q, w in rows])


def test_pareto_mask_keeps_exactly_the_undominated_rows():
    assert pareto_mask(table()).tolist() == [True, True, False, True, False]
    assert pareto_mask(table().iloc[:0]).tolist() == []
    # equal rows do not dominate each other
    twice = pd.concat([table().iloc[:1]] * 2, ignore_index=True)
    assert pareto_mask(twice).tolist() == [True, True]


def test_ternary_figure_places_each_row_at_its_weights_coloured_by_the_kpi():
    fig = ternary_figure(table(), "kpi.quality")
    tr = fig.data[0]
    assert list(tr.a) == [100, 0, 0, 50, 0] and list(tr.b) == [0, 100, 0, 50, 50]
    assert list(tr.marker.color) == [100, 100, 100, 120, 110]
    assert list(tr.customdata) == ["a", "b", "c", "d", "e"]
    with pytest.raises(ValueError, match="kpi.nothing"):
        ternary_figure(table(), "kpi.nothing")


def test_pareto_figure_marks_the_front_in_each_panel():
    fig = pareto_figure(table())
    fronts = [t for t in fig.data if t.name == "Pareto front"]
    assert len(fronts) == 3
    assert all(sorted(t.customdata) == ["a", "b", "d"] for t in fronts)
    assert [list(t.x) for t in fronts] == [[2, 0, 1], [5, 5, 3], [100, 100, 120]]
    assert "3 of 5 rows" in fig.layout.title.text


def test_export_refuses_an_unknown_format():
    with pytest.raises(ValueError, match="png or svg"):
        figure_image(ternary_figure(table()), "gif")


@pytest.mark.skipif(not (shutil.which("chromium") or shutil.which("google-chrome")), reason="no Chrome for kaleido")
def test_figures_export_as_png_and_svg():
    fig = pareto_figure(table())
    assert figure_image(fig, "png")[:8] == b"\x89PNG\r\n\x1a\n"
    svg = figure_image(ternary_figure(table()), "svg")
    assert b"<svg" in svg[:500] and b"economic" in svg
    assert IMAGE_FORMATS == ("png", "svg")
