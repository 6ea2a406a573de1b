"""Product loading and validation (SPEC §1): one test per kind of bad input.

The checks of the table itself (its header, ids, cells and limits: hrc_core.product_table) are
tested in test_product_table.py; those of the graphs and of who completes each task, here."""
from __future__ import annotations

from dataclasses import replace

import pytest

from conftest import DATA, FIXTURES, HEADER, csv_bytes, mini_rows, set_cell
from hrc_core.product import (DifficultyWeights, Eligibility, ProductError, Thresholds, bits, difficulty_classes,
                              load_product, parse_product)


def problems_of(data: bytes):
    with pytest.raises(ProductError) as info:
        parse_product(data)
    return info.value.problems


def has(problems, row_id, column, text=""):
    return any(p.id == row_id and p.column == column and text in p.message for p in problems)


def test_mini_product_loads(mini_bytes):
    p = parse_product(mini_bytes, "mini")
    assert p.ids == ("1", "2", "3", "4")
    assert p.levels == (1, 2, 2, 3)
    assert p.degrees == (2, 2, 1, 1)
    assert p.difficulties() == pytest.approx((12.0, 12.0, 9.6, 9.6))
    assert [c.ergonomic_risk for c in p.components] == [0.0, 0.0, 0.5, 1.0]
    assert len(p.sha256) == 64


def test_difficulty_weights_apply(mini_bytes):
    p = parse_product(mini_bytes)
    w = DifficultyWeights(liaison=0.0, strength=2.0)
    assert p.difficulties(w)[0] == pytest.approx(2 * 1 + 2 + 2 + 0 + 1.2 + 1)


def test_round_trip_csv_keeps_extras(mini_bytes):
    header = HEADER + ["notes"]
    rows = [r + ["=cmd"] for r in mini_rows()]
    p = parse_product(csv_bytes(rows, header))
    again = parse_product(p.to_csv().encode())
    assert again.components == p.components
    assert again.components[0].extra == {"notes": "=cmd"}


def test_unreachable():
    rows = set_cell(mini_rows(), "4", "connections", "")
    set_cell(rows, "2", "connections", "1")
    probs = problems_of(csv_bytes(rows))
    assert has(probs, "4", "connections", "not reachable")


def test_precedence_cycle():
    header = HEADER + ["predecessors"]
    rows = [r + [""] for r in mini_rows()]
    set_cell(rows, "2", "predecessors", "3", header)
    set_cell(rows, "3", "predecessors", "4", header)
    set_cell(rows, "4", "predecessors", "2", header)
    probs = problems_of(csv_bytes(rows, header))
    assert any(p.column == "predecessors" and "cycle" in p.message for p in probs)


def test_task_no_operator_can_complete():
    rows = set_cell(mini_rows(), "3", "human_feasibility", "0")
    set_cell(rows, "3", "cobot_feasibility", "0.5")
    probs = problems_of(csv_bytes(rows))
    assert has(probs, "3", "human_feasibility", "no operator can complete")


def test_task_only_cobot_can_do_but_not_low_difficulty():
    rows = set_cell(mini_rows(), "3", "human_feasibility", "0")
    set_cell(rows, "3", "strength", "10")   # difficulty 18.6: Medium
    probs = problems_of(csv_bytes(rows))
    assert has(probs, "3", "human_feasibility", "only the cobot")


def test_hard_disk_drive_as_printed_is_refused():
    with pytest.raises(ProductError) as info:
        load_product(FIXTURES / "hard_disk_drive_as_printed.csv")
    assert {p.id for p in info.value.problems} == {"3", "4"}
    assert all(p.column == "human_feasibility" for p in info.value.problems)


def european(data: bytes) -> bytes:
    """A product CSV as European Excel saves it: semicolons, decimal commas, Windows-1252."""
    import csv as _csv
    import io as _io
    rows = list(_csv.reader(_io.StringIO(data.decode("utf-8"))))
    out = _io.StringIO()
    w = _csv.writer(out, delimiter=";", lineterminator="\r\n")
    for r in rows:
        w.writerow([c.replace(".", ",") if c.replace(".", "", 1).isdigit() else c for c in r])
    return out.getvalue().encode("cp1252")


def test_european_excel_csv_is_detected_and_read_like_the_original():
    from hrc_core.csv_dialect import sniff
    original = (DATA / "electric_meter.csv").read_bytes()
    euro = european(original.replace(b"current bus bars", "courant bus bars \u00e9".encode()))
    assert b";" in euro and b"2,4" in euro
    d = sniff(euro)
    assert d.delimiter == ";" and "semicolon" in d.note and "Windows-1252" in d.note and "decimal commas" in d.note
    a, b = load_product(original), load_product(euro)
    assert b.components[0].name == "courant bus bars \u00e9 and shunts"
    assert [c.connections for c in a.components] == [c.connections for c in b.components]
    assert list(a.difficulties()) == list(b.difficulties()) and a.levels == b.levels
    assert sniff(original).note == ""


def test_missing_file_is_a_product_error(tmp_path):
    with pytest.raises(ProductError):
        load_product(tmp_path / "nope.csv")


# ---------------------------------------------------------------- eligibility
def test_level_rule(mini_bytes):
    p = parse_product(mini_bytes)
    e = Eligibility(p)
    assert bits(e.mask) == [3]                 # only the outermost level (pcb, level 3)
    e.remove(3)
    assert bits(e.mask) == [1, 2]              # level 2: cover, screw
    e.remove(1)                                 # cover off: base (level 1) touches a removed part
    assert bits(e.mask) == [0, 2]
    e.remove(2)
    e.remove(0)
    assert e.done and e.mask == 0


def test_explicit_precedence_replaces_levels():
    header = HEADER + ["predecessors"]
    rows = [r + [""] for r in mini_rows()]
    set_cell(rows, "1", "predecessors", "2;3", header)
    set_cell(rows, "2", "predecessors", "4", header)
    p = parse_product(csv_bytes(rows, header))
    assert p.uses_precedence
    e = Eligibility(p)
    assert bits(e.mask) == [2, 3]
    e.remove(3)
    assert bits(e.mask) == [1, 2]
    e.remove(1)
    e.remove(2)
    assert bits(e.mask) == [0]


def test_difficulty_classes(mini_bytes):
    p = parse_product(mini_bytes)
    assert difficulty_classes(p, DifficultyWeights(), Thresholds()) == (0, 0, 0, 0)
    assert difficulty_classes(p, DifficultyWeights(), Thresholds(TD1=10, TD2=11)) == (2, 2, 0, 0)


def test_thresholds_validated():
    with pytest.raises(ValueError, match="TD1"):
        Thresholds(TD1=20, TD2=19)


def test_with_ergonomic_risks_changes_only_that_column(mini_bytes):
    from hrc_core.product import with_ergonomic_risks
    p = parse_product(mini_bytes, "mini")
    q, changes = with_ergonomic_risks(p, {"1": "High", "3": "Medium", "4": "low"})
    assert changes == [("1", "Low", "High"), ("4", "High", "Low")]
    assert [c.ergonomic_risk for c in q.components] == [1.0, 0.0, 0.5, 0.0]
    for a, b in zip(p.components, q.components):
        assert replace(a, ergonomic_risk=0) == replace(b, ergonomic_risk=0)
    with pytest.raises(ProductError) as info:
        with_ergonomic_risks(p, {"9": "High", "2": "Extreme"})
    assert {(x.id, x.column) for x in info.value.problems} == {("9", "task"), ("2", "ergonomic_risk")}


# ---------------------------------------------------------------- bounds (issue 11, items 2 and 3)
def _complete_precedence(n: int) -> bytes:
    header = HEADER + ["predecessors"]
    ids = [str(i) for i in range(1, n + 1)]
    rows = [[i, f"part {i}", "1", "1", "1", "1", "1", "0", "1", "1", "0", "Low", "10", "10", "A",
             "" if i == "1" else "1", "1" if i == "1" else "0", ";".join(j for j in ids if j != i)] for i in ids]
    rows[0][HEADER.index("connections")] = ";".join(ids[1:])
    return csv_bytes(rows, header)


def test_cycles_are_reported_without_enumerating_them():
    """Every component waits for all others: 2^n cycles. 11 rows took 29 s and 1.75 GB before; 200 take
    no time now (the count of cycles is never computed)."""
    (p,) = problems_of(_complete_precedence(200))
    assert (p.id, p.column) == ("1", "predecessors")
    assert p.message == "precedence cycle: 1 -> 2 -> 1 (200 components wait for each other here)"


def test_one_cycle_per_group_of_components_on_cycles():
    header = HEADER + ["predecessors"]
    rows = [r + [""] for r in mini_rows()]
    set_cell(rows, "1", "predecessors", "2", header)
    set_cell(rows, "2", "predecessors", "1", header)
    set_cell(rows, "3", "predecessors", "4", header)
    set_cell(rows, "4", "predecessors", "3", header)
    msgs = sorted(p.message for p in problems_of(csv_bytes(rows, header)))
    assert msgs == ["precedence cycle: 1 -> 2 -> 1", "precedence cycle: 3 -> 4 -> 3"]


# ---------------------------------------------------------------- downloads (issue 11, item 8)
def test_spreadsheet_safe_csv_neutralises_formulas_and_keeps_the_graph():
    from hrc_core.product import spreadsheet_safe_csv
    rows = set_cell(mini_rows(), "2", "name", '=HYPERLINK("http://example.invalid","x")')
    for r in rows:                      # component 3 becomes "-3", referred to from 1
        r[0] = "-3" if r[0] == "3" else r[0]
    set_cell(rows, "1", "connections", "2;-3")
    set_cell(rows, "1", "tool", "@A")
    data = csv_bytes(rows)
    safe = spreadsheet_safe_csv(data)
    text = safe.decode()
    assert "'=HYPERLINK" in text and ",'@A," in text and "2;'-3" in text
    import csv as _csv
    import io as _io
    cells = [c for row in _csv.reader(_io.StringIO(text)) for c in row]
    assert not any(c.startswith(("=", "+", "-", "@")) for c in cells)
    again = parse_product(safe)
    assert again.ids == ("1", "2", "'-3", "4") and again.graph.has_edge("1", "'-3")
    ok = csv_bytes(mini_rows())
    assert spreadsheet_safe_csv(ok) == ok       # nothing to neutralise: the same bytes, the same sha256
