"""hrc_core.dashboard.product_slot without Streamlit: the session's product, uploads, edits, case studies."""
from __future__ import annotations

from conftest import DATA, csv_bytes, mini_rows, set_cell
from hrc_core.dashboard.product_guide import CASE_STUDIES, COLUMN_HELP
from hrc_core.dashboard.product_slot import ProductSlot
from hrc_core.dashboard.product_table import table_from_csv

METER = (DATA / "electric_meter.csv").read_bytes()
DISK = (DATA / "hard_disk_drive.csv").read_bytes()


def test_a_refused_upload_leaves_the_product_as_it_was():
    slot = ProductSlot()
    assert slot.open(METER, "electric_meter", "case study") == []
    before = (slot.product, slot.data, slot.base_table, slot.editor_version)
    rows = set_cell(mini_rows(), "3", "weight", "heavy")
    problems = slot.upload(csv_bytes(rows), "mini.csv", key="f1")
    assert [(p.id, p.column) for p in problems] == [("3", "weight")]
    assert (slot.product, slot.data, slot.base_table, slot.editor_version) == before
    assert slot.upload(csv_bytes(rows), "mini.csv", key="f1") == problems   # a rerun does not redo it
    assert slot.upload(b"\x89PNG\r\n", "photo.png", key="f2")[0].message.startswith("'photo.png' is not a .csv")
    assert slot.product is before[0]
    assert slot.upload(DISK, "disk.csv", key="f3") == [] and slot.product.n == 15
    assert slot.editor_version == before[3] + 1 and slot.upload_problems == []


def test_a_refused_upload_can_be_fixed_in_the_editor():
    slot = ProductSlot()
    slot.open(METER, "electric_meter", "case study")
    meter = slot.product
    rows = set_cell(mini_rows(), "3", "weight", "heavy")
    slot.upload(csv_bytes(rows), "mini.csv", key="f1")
    assert slot.edit_refused_upload()
    assert slot.product is meter                                  # still the valid one
    assert [(p.id, p.column) for p in slot.draft_problems] == [("3", "weight")]
    table = slot.base_table.copy()
    table.loc[table["id"] == "3", "weight"] = "2"
    assert slot.apply_edits(table) == []
    assert slot.product.n == 4 and slot.product.name == "mini" and slot.source.startswith("edited")


def test_edits_are_validated_and_an_invalid_edit_keeps_the_valid_product():
    slot = ProductSlot()
    slot.open(METER, "electric_meter", "case study")
    meter = slot.product
    assert slot.apply_edits(slot.base_table.copy()) == [] and slot.product is meter and slot.data == METER
    bad = slot.base_table.copy()
    bad.loc[4, "liaison_property"] = "7"
    bad.loc[6, "origin"] = "1"
    problems = slot.apply_edits(bad)
    assert {(p.id, p.column) for p in problems} == {("5", "liaison_property"), ("12", "origin")}
    assert slot.product is meter and slot.data == METER
    good = slot.base_table.copy()
    good.loc[0, "name"] = "bus bars"
    assert slot.apply_edits(good) == []
    assert slot.product.components[0].name == "bus bars" and slot.data != METER
    assert slot.apply_edits(slot.base_table.copy()) == [] and slot.data == METER   # undone: the file's bytes


def test_every_case_study_opens_and_every_template_column_has_help():
    for label in CASE_STUDIES:
        slot = ProductSlot()
        assert slot.open_case_study(label) == [], label
        assert slot.product is not None and slot.source == f"case study: {label}"
    template = table_from_csv((DATA / "template.csv").read_bytes())
    assert set(template.columns) <= set(COLUMN_HELP)


def test_set_cells_changes_only_those_cells_and_refuses_unknown_ids_and_columns():
    slot = ProductSlot()
    slot.open(METER, "electric_meter", "case study")
    before = table_from_csv(slot.data)
    assert slot.set_cells("ergonomic_risk", {"1": "High", "2": "Low"}, "ergonomics") == []
    after = table_from_csv(slot.data)
    changed = {(r, c) for c in before.columns for r in before.index if before.loc[r, c] != after.loc[r, c]}
    assert changed <= {(0, "ergonomic_risk"), (1, "ergonomic_risk")}
    assert after.loc[0, "ergonomic_risk"] == "High" and slot.source == "ergonomics"
    product = slot.product
    problems = slot.set_cells("ergonomic_risk", {"999": "Low"}, "x") + slot.set_cells("no_column", {"1": "x"}, "x")
    assert [(p.id, p.column) for p in problems] == [("999", "id"), ("", "no_column")]
    assert slot.product is product
    assert ProductSlot().set_cells("ergonomic_risk", {"1": "Low"}, "x")[0].message == "there is no product to change"
