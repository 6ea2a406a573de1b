"""The product table (SPEC §1, hrc_core.product_table): its header, ids, cells and limits, each
problem naming its row id and column. The files go through parse_product / load_product, as users'."""
from __future__ import annotations

import pytest

import hrc_core.product
import hrc_core.product_table
from conftest import HEADER, csv_bytes, mini_rows, set_cell
from hrc_core.product import ProductError, load_product, parse_product
from hrc_core.product_table import MAX_BYTES, MAX_LINKS, MAX_ROWS
from test_product import _complete_precedence, has, problems_of


def test_the_columns_and_limits_are_still_importable_from_product():
    names = [n for n in vars(hrc_core.product_table) if n.isupper()]
    assert {"MAX_BYTES", "MAX_LINKS", "REQUIRED_COLUMNS", "ERGONOMIC_LEVELS"} <= set(names)
    for name in names:
        assert getattr(hrc_core.product, name) is getattr(hrc_core.product_table, name)
        assert name in hrc_core.product.__all__


# ---------------------------------------------------------------- header, ids, cells
def test_missing_columns():
    header = [h for h in HEADER if h not in ("strength", "tool")]
    rows = [[v for h, v in zip(HEADER, r) if h in header] for r in mini_rows()]
    probs = problems_of(csv_bytes(rows, header))
    assert has(probs, "", "strength", "missing") and has(probs, "", "tool", "missing")


def test_column_names_are_exact_and_hint_given():
    header = ["Strength" if h == "strength" else h for h in HEADER]
    probs = problems_of(csv_bytes(mini_rows(), header))
    assert has(probs, "", "strength", "'Strength'")


def test_text_in_number():
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "3", "weight", "heavy")))
    assert has(probs, "3", "weight", "not a number")


@pytest.mark.parametrize("value", ["nan", "NaN", "inf", "-inf"])
def test_nan_and_inf(value):
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "2", "size", value)))
    assert has(probs, "2", "size", "finite")


def test_empty_number():
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "2", "positioning", " ")))
    assert has(probs, "2", "positioning", "empty")


def test_negative():
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "4", "strength", "-1")))
    assert has(probs, "4", "strength", "negative")


@pytest.mark.parametrize("column,value,text", [("liaison_property", "3", "between 1 and 2"),
                                               ("liaison_property", "0.5", "between 1 and 2"),
                                               ("destructive", "2", "0 or 1"),
                                               ("hazardous", "yes", "0 or 1"),
                                               ("origin", "0.5", "0 or 1")])
def test_out_of_range(column, value, text):
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "3", column, value)))
    assert has(probs, "3", column, text)


def test_unknown_label():
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "2", "ergonomic_risk", "Extreme")))
    assert has(probs, "2", "ergonomic_risk", "Low, Medium or High")


def test_ergonomic_numbers_accepted():
    rows = set_cell(mini_rows(), "2", "ergonomic_risk", "0.5")
    rows = set_cell(rows, "3", "ergonomic_risk", "high")
    p = parse_product(csv_bytes(rows))
    assert [c.ergonomic_risk for c in p.components] == [0.0, 0.5, 1.0, 1.0]


def test_duplicate_ids():
    rows = mini_rows()
    rows[3][0] = "3"
    probs = problems_of(csv_bytes(rows))
    assert has(probs, "3", "id", "duplicate")


def test_empty_id():
    rows = mini_rows()
    rows[2][0] = ""
    probs = problems_of(csv_bytes(rows))
    assert has(probs, "row 3", "id", "empty")


def test_unknown_id_in_connections():
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "4", "connections", "2;99")))
    assert has(probs, "4", "connections", "'99'")


def test_unknown_id_in_predecessors():
    header = HEADER + ["predecessors"]
    rows = [r + [""] for r in mini_rows()]
    set_cell(rows, "1", "predecessors", "2;x7", header)
    probs = problems_of(csv_bytes(rows, header))
    assert has(probs, "1", "predecessors", "'x7'")


def test_no_origin():
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "1", "origin", "0")))
    assert has(probs, "", "origin", "no row")


def test_several_origins():
    probs = problems_of(csv_bytes(set_cell(mini_rows(), "4", "origin", "1")))
    assert has(probs, "4", "origin", "several")


def test_empty_file():
    assert "empty" in problems_of(b"")[0].message
    assert "empty" in problems_of(b"  \n\n")[0].message


def test_header_only():
    assert "no component rows" in problems_of(csv_bytes([]))[0].message


def test_not_utf8_nor_windows_1252():
    data = csv_bytes(set_cell(mini_rows(), "2", "name", "caf")).replace(b"caf", b"caf\x81\x8d")
    assert "UTF-8" in problems_of(data)[0].message


def test_not_a_csv():
    assert "not a CSV" in problems_of(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")[0].message
    assert "does not look like a CSV" in problems_of(b"just some words\nand more words\n")[0].message


def test_ragged_row():
    rows = mini_rows()
    rows[1] = rows[1][:-2]
    probs = problems_of(csv_bytes(rows))
    assert has(probs, "2", "", "fields")


def test_too_many_bytes(tmp_path):
    path = tmp_path / "big.csv"
    path.write_bytes(b"x" * (MAX_BYTES + 1))
    with pytest.raises(ProductError) as info:
        load_product(path)
    assert "limit" in info.value.problems[0].message
    assert "limit" in problems_of(b"x" * (MAX_BYTES + 1))[0].message


def test_too_many_rows():
    row = mini_rows()[2]
    rows = [[str(k)] + row[1:] for k in range(MAX_ROWS + 1)]
    assert "limit" in problems_of(csv_bytes(rows))[0].message


def test_all_problems_reported_at_once():
    rows = set_cell(mini_rows(), "2", "weight", "heavy")
    set_cell(rows, "3", "ergonomic_risk", "?")
    set_cell(rows, "4", "connections", "2;nope")
    probs = problems_of(csv_bytes(rows))
    assert has(probs, "2", "weight") and has(probs, "3", "ergonomic_risk") and has(probs, "4", "connections")


def test_nominal_times_come_in_pairs():
    header = HEADER + ["human_time"]
    rows = [r + ["10"] for r in mini_rows()]
    probs = problems_of(csv_bytes(rows, header))
    assert has(probs, "", "cobot_time", "pairs")


def test_nominal_time_positive():
    header = HEADER + ["human_time", "cobot_time"]
    rows = [r + ["10", "12"] for r in mini_rows()]
    set_cell(rows, "2", "cobot_time", "0", header)
    probs = problems_of(csv_bytes(rows, header))
    assert has(probs, "2", "cobot_time", "greater than 0")


# ---------------------------------------------------------------- bounds (issue 11, items 2 and 3)
@pytest.mark.parametrize("column, value, words", [
    ("strength", "1e308", "must be at most 1,000,000, got 1e308"),
    ("human_feasibility", "1000001", "must be at most 1,000,000"),
    ("human_time", "1e308", "must be at most 86,400 s, got 1e308"),
    ("cobot_time", "86401", "must be at most 86,400 s"),
    ("cobot_time", "inf", "'inf' is not a finite number (at most 86,400 s)"),
])
def test_every_number_has_an_upper_bound_stated_in_the_message(column, value, words):
    header = HEADER + ["human_time", "cobot_time"]
    rows = [r + ["10", "10"] for r in mini_rows()]
    assert parse_product(csv_bytes(set_cell([list(r) for r in rows], "2", column, "86400", header), header))
    probs = problems_of(csv_bytes(set_cell(rows, "2", column, value, header), header))
    assert has(probs, "2", column, words), probs


def test_a_cell_of_unknown_ids_gives_a_few_problems_not_thousands():
    rows = set_cell(mini_rows(), "3", "connections", ";".join(f"x{k}" for k in range(10_000)) + ";1")
    probs = problems_of(csv_bytes(rows))
    assert [p.message for p in probs][-1] == "... and 9,995 more unknown ids" and len(probs) == 6


def test_a_file_with_too_many_problems_lists_a_bounded_number():
    rows = [set_cell(mini_rows(), "1", "weight", "w")[0][:] for _ in range(1500)]
    for k, r in enumerate(rows):
        r[0] = f"c{k}"
        r[HEADER.index("strength")] = "s"
    probs = problems_of(csv_bytes(rows))
    assert len(probs) <= 1_003 and "were not checked; fix these first" in probs[0].message


def test_too_many_columns_are_refused_with_the_limit():
    header = HEADER + [f"extra{k}" for k in range(300)]
    rows = [r + [""] * 300 for r in mini_rows()]
    assert "the limit is 256 columns" in problems_of(csv_bytes(rows, header))[0].message


def test_the_graph_columns_have_an_upper_bound_on_ids():
    (p,) = problems_of(_complete_precedence(300))            # 300 * 299 predecessors + 2 * 299 connections
    assert p.column == "connections and predecessors" and "90,298 ids" in p.message
    assert f"the limit is {MAX_LINKS:,}" in p.message and "row id '1' alone lists 598" in p.message
