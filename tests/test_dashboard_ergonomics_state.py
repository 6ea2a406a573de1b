"""hrc_core.dashboard.ergonomics_state: the Ergonomics page's data without Streamlit."""
from __future__ import annotations

from conftest import DATA
from hrc_core.dashboard.app_state import ProductSlot
from hrc_core.dashboard.ergonomics_state import RISKS_FROM, ErgonomicsState
from hrc_core.product import load_product

FAN = (DATA / "standing_fan_angles.csv").read_bytes()
METER = (DATA / "electric_meter.csv").read_bytes()
FAN_LEVELS = {"1": "Medium", "2": "High", "3": "High", "4": "High", "5": "High"}


def test_a_file_is_read_once_per_key_and_a_refused_one_keeps_the_last_good():
    erg = ErgonomicsState()
    erg.upload(("a", "angles"), FAN, "fan.csv", "angles")
    rows = erg.rows
    assert len(rows) == 5 and (erg.name, erg.kind, erg.problems, erg.file_stem) == ("fan.csv", "angles", [], "fan")
    erg.upload(("a", "angles"), b"not read again", "fan.csv", "angles")        # the same key: not read again
    assert erg.rows is rows
    erg.upload(("b", "angles"), b"task,duration\nx,y\n", "bad.csv", "angles")
    assert erg.problems and erg.refused == "bad.csv" and erg.rows is rows and erg.name == "fan.csv"
    erg.upload_cleared()                                                        # the uploader emptied
    assert (erg.upload_key, erg.problems, erg.refused) == (None, [], "") and erg.rows is rows


def test_the_assessment_is_worked_out_again_only_when_rows_or_cycle_time_change():
    erg = ErgonomicsState()
    erg.upload(("a", "angles"), FAN, "fan.csv", "angles")
    first = erg.assessment()
    assert first is not None and erg.assessment() is first
    erg.cycle_time = 1.0                                  # shorter than the tasks: cannot be assessed
    assert erg.assessment() is None and erg.assess_problems
    erg.cycle_time = 40.0
    assert erg.assessment() is not None and erg.assessment() is not first


def test_preview_and_apply_change_only_the_ergonomic_risk_and_say_so_until_another_product():
    erg = ErgonomicsState()
    erg.upload(("a", "angles"), FAN, "fan.csv", "angles")
    erg.assessment()
    slot = ProductSlot()
    assert not slot.open(METER, "electric_meter.csv", "the meter")
    before = slot.product
    preview = erg.preview(before)
    assert preview.levels == FAN_LEVELS and preview.not_applied == [] and preview.changes
    assert all(before.components[before.index(cid)].ergonomic_label == old for cid, old, _ in preview.changes)
    assert erg.apply(slot, preview.changes) == []
    after = slot.product
    assert {c.id: c.ergonomic_label for c in after.components if c.id in FAN_LEVELS} == FAN_LEVELS
    assert slot.source == f"the meter{RISKS_FROM}fan.csv"
    assert erg.applied_message(after).startswith(f"Applied {len(preview.changes)} change(s)")
    assert erg.applied_message(before) is None
    erg.apply(slot, [])                                   # a second apply replaces the file's name, not adds
    assert slot.source.count(RISKS_FROM) == 1
