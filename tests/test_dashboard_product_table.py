"""hrc_core.dashboard.product_table: CSV bytes to a text table and back, problems as rows."""
from __future__ import annotations

import pytest

from conftest import DATA
from hrc_core.dashboard.product_table import csv_from_table, problem_rows, table_from_csv
from hrc_core.errors import Problem
from hrc_core.product import MAX_BYTES, load_product

METER = (DATA / "electric_meter.csv").read_bytes()


def test_table_round_trip_keeps_the_file():
    table = table_from_csv(METER)
    assert table.shape == (35, 18) and table.loc[0, "id"] == "1"
    assert all(str(t) == "string" for t in table.dtypes)
    again = load_product(csv_from_table(table))
    assert again.ids == load_product(METER).ids


@pytest.mark.parametrize("data, words", [
    (b"\xff\xfe\x00\x01", "UTF-16 text, save it as UTF-8"),
    (b"\x89PNG\r\n\x1a\n\x00\x00", "binary"),
    (b"id,name\n1,caf\x81\x8d\n", "UTF-8"),          # neither UTF-8 nor Windows-1252
    (b"x" * (MAX_BYTES + 1), "limit"),
])
def test_table_refuses_unreadable_files(data, words):
    from hrc_core.product import ProductError
    with pytest.raises(ProductError, match=words):
        table_from_csv(data)


def test_problem_rows_name_the_row_and_the_column_or_say_whole():
    rows = problem_rows([Problem("3", "weight", "not a number"), Problem("", "", "the file is empty")])
    assert rows == [{"row (id)": "3", "column": "weight", "problem": "not a number"},
                    {"row (id)": "(whole file)", "column": "(whole row)", "problem": "the file is empty"}]
