"""hrc_core/training/uncertain_settings.py: the grouped uncertain-cell knobs, nested in Python, flat in files."""
import json

import pytest

from hrc_core.settings import CellSettings
from hrc_core.training import PRESETS, TrainingSettings
from hrc_core.training.settings import FILE_ORDER
from hrc_core.training.uncertain_settings import FILE_KEYS, Anchoring, RobustSelection


def test_a_flat_file_key_sets_its_grouped_field():
    st = TrainingSettings.of(validation=7, validation_confirm=0, anchor=False, anchor_bonus=3.5)
    assert st.selection == RobustSelection(episodes=7, confirm=0)
    assert st.anchoring == Anchoring(enabled=False, bonus=3.5)
    assert st.replace(validation_margin=2.0).selection.margin == 2.0
    assert st.replace(validation_margin=2.0).selection.episodes == 7           # the rest of the group kept
    assert TrainingSettings().replace(selection=RobustSelection(episodes=7, confirm=0), anchor_bonus=3.5,
                                      anchor=False) == st


def test_files_keep_the_flat_names_in_their_old_order():
    d = TrainingSettings.of(validation=7, anchor_plan_first=True).to_dict()
    assert list(d) == [*FILE_ORDER, "human", "cobot"]
    assert d["validation"] == 7 and d["anchor_plan_first"] is True and d["anchor"] is True
    assert "selection" not in d and "anchoring" not in d
    assert set(FILE_KEYS) <= set(FILE_ORDER)
    for preset in PRESETS.values():                      # a round trip through JSON gives the same settings
        assert TrainingSettings.from_dict(json.loads(json.dumps(preset.to_dict()))) == preset


def test_a_bad_value_is_refused_with_its_file_key():
    for key, bad in (("validation", -1), ("validation_every", 0), ("validation_margin", 101),
                     ("validation_confirm", 2.5), ("validation_confirm_margin", True), ("anchor_bonus", -1)):
        with pytest.raises(ValueError, match=f"^{key} must be"):
            TrainingSettings.of(**{key: bad})
    with pytest.raises(ValueError, match="selection must be a RobustSelection"):
        TrainingSettings(selection={"episodes": 3})


def test_one_resolver_decides_what_applies_on_a_cell():
    st = TrainingSettings()
    calm, rough = CellSettings(), CellSettings(variable_times=True, failures=True)
    assert (st.resolve(calm).robust, st.resolve(calm).anchored, st.resolve(calm).keep_best) == (False, False, True)
    assert (st.resolve(rough).robust, st.resolve(rough).anchored, st.resolve(rough).keep_best) == (True, True, False)
    assert st.resolve(rough).early_stop is None and st.resolve(calm).early_stop == st.early_stop
    assert not st.replace(validation=0).resolve(rough).robust
    assert not st.replace(anchor=False).resolve(rough).anchored
    assert not st.resolve(rough.replace(outcome_model="fuzzy")).anchored      # the exact planner solves crisp only
    nominal = st.replace(nominal_training=True).resolve(rough)
    assert nominal.learns_on == rough.nominal() and nominal.keep_best and nominal.robust


def test_a_study_sets_the_grouped_knobs_by_their_flat_names():
    from hrc_core.study_spec import _build
    cs, ts = _build({"validation": 3, "anchor_bonus": 5, "variable_times": True})
    assert ts.selection.episodes == 3 and ts.anchoring.bonus == 5.0 and isinstance(ts.anchoring.bonus, float)
    assert cs.variable_times
