"""Tests of hrc_core.study_table: a study's output folder (rows.csv appended line by line, rows.parquet,
plans/, products/, study.json), one writer at a time, a reader that changes nothing. Running studies
is tested in tests/test_study.py."""
from __future__ import annotations

import hashlib
import json
import os

import pytest

from conftest import DATA
from hrc_core import study_table as ST
from hrc_core.study import RowResult
from hrc_core.study_spec import parse_study
from hrc_core.study_table import (CSV_NAME, LOCK_NAME, MANIFEST, PARQUET_NAME, PLANS_DIR, PRODUCTS_DIR,
                                  StudyBusy, StudyTable, read_plan, read_product_csv, read_table)


def result(key: str, **row) -> RowResult:
    """A finished row: its plan's JSON names its key, so that each row's plan is told apart."""
    return RowResult(key, {"row_key": key, **row}, json.dumps({"schema": "hrc-plan/2", "row": key}), {}, {})


@pytest.fixture
def out(tmp_path):
    return tmp_path / "study"


@pytest.fixture
def no_parquet_while_running(monkeypatch):
    """The Parquet file is rewritten only when the table closes (the rate limit never reached)."""
    monkeypatch.setattr(ST, "PARQUET_EVERY", 1e12)


def written(out, *results) -> StudyTable:
    """A table written whole by one study that then closed it."""
    t = StudyTable(out, lock=True)
    for r in results:
        t.append(r)
    t.close()
    return t


# ---------------------------------------------------------------- the folder
def test_the_folder_and_its_plans_folder_are_created(out):
    t = StudyTable(out / "deeper")
    assert (out / "deeper" / PLANS_DIR).is_dir()
    assert t.rows() == [] and t.keys() == set() and t.header is None
    assert not (out / "deeper" / CSV_NAME).exists()                # no line before the first row


def test_a_folder_that_cannot_be_created_is_named(tmp_path):
    (tmp_path / "a_file").write_text("x")
    where = tmp_path / "a_file" / "study"
    with pytest.raises(OSError) as info:
        StudyTable(where)
    assert str(info.value).startswith(f"cannot create {where}: ")


# ---------------------------------------------------------------- appending rows
def test_each_row_is_its_plan_then_its_line_in_order(out):
    t = StudyTable(out, lock=True)
    a, b = result("k1", seed=0, label="first"), result("k0", seed=1, label="second")
    t.append(a)
    t.append(b)
    assert (out / CSV_NAME).read_text() == "row_key,seed,label\nk1,0,first\nk0,1,second\n"
    assert t.rows() == [{"row_key": "k1", "seed": "0", "label": "first"},      # text, in the order they finished
                        {"row_key": "k0", "seed": "1", "label": "second"}]
    assert t.keys() == {"k0", "k1"}
    assert t.plan_path("k1") == out / PLANS_DIR / "k1.json"
    assert read_plan(out, "k1") == a.plan_json and read_plan(out, "k0") == b.plan_json
    t.close()


def test_a_new_column_widens_the_header_and_earlier_rows_get_empty_cells(out):
    t = StudyTable(out, lock=True)
    t.append(result("a", seed=0))
    t.append(result("b", seed=1, gap=0.25))
    t.append(result("c", gap=0.5))                                  # a column the header has, missing here
    assert t.header == ["row_key", "seed", "gap"]
    assert t.rows() == [{"row_key": "a", "seed": "0", "gap": ""},
                        {"row_key": "b", "seed": "1", "gap": "0.25"},
                        {"row_key": "c", "seed": "", "gap": "0.5"}]
    t.close()


def test_text_cells_are_one_line_and_never_run_as_formulas(out):
    t = StudyTable(out, lock=True)
    t.append(result("a", label="=HYPERLINK(1)", product="two\nlines", score=-3))
    (row,) = t.rows()
    assert row["label"] == "'=HYPERLINK(1)"                         # csvio.safe_cell's rule
    assert row["product"] == "two lines"
    assert row["score"] == "-3"                                     # a number is not text: left as it is
    assert (out / CSV_NAME).read_bytes().count(b"\n") == 2           # header and one line
    t.close()


def test_a_reopened_writer_appends_under_the_same_header(out):
    written(out, result("a", seed=0, label="x"))
    t = StudyTable(out, lock=True)
    assert t.header == ["row_key", "seed", "label"]
    t.append(result("b", label="y", seed=1))                        # another key order: the header decides
    assert [r["row_key"] for r in t.rows()] == ["a", "b"]
    assert (out / CSV_NAME).read_text().splitlines()[-1] == "b,1,y"
    t.close()


# ---------------------------------------------------------------- a line cut short
def test_the_writer_drops_a_line_cut_short_by_a_kill(out):
    written(out, result("a", seed=0), result("b", seed=1))
    path = out / CSV_NAME
    whole = path.read_bytes()
    path.write_bytes(whole + b"c,2")                               # killed before the line's newline
    t = StudyTable(out, lock=True)
    assert path.read_bytes() == whole
    assert t.keys() == {"a", "b"}
    t.append(result("c", seed=2))
    assert [r["seed"] for r in t.rows()] == ["0", "1", "2"]
    t.close()


def test_a_reader_never_cuts_the_line_a_study_is_writing(out):
    # moved from tests/test_heavy_work.py (issue 26); the table is now written with StudyTable itself
    written(out, result("a", seed=0), result("b", seed=1))
    path = out / CSV_NAME
    whole = path.read_bytes()
    path.write_bytes(whole + b"half a li")            # the writer is in the middle of a line
    assert len(StudyTable(out).rows()) == 2           # the page's list reads two rows...
    assert path.read_bytes() == whole + b"half a li"  # ...and leaves the file alone


def test_a_header_cut_short_is_dropped_and_written_again(out):
    out.mkdir()
    (out / CSV_NAME).write_bytes(b"row_key,se")                    # killed while writing the header
    t = StudyTable(out, lock=True)
    assert t.header is None and t.rows() == []
    t.append(result("a", seed=0))
    assert (out / CSV_NAME).read_text() == "row_key,seed\na,0\n"
    t.close()


def test_read_table_leaves_out_a_line_still_being_written(out):
    written(out, result("a", seed=0, label="x"), result("b", seed=1, label="y"))
    path = out / CSV_NAME
    whole = path.read_bytes()
    path.write_bytes(whole + b"c,2,ha")
    assert list(read_table(out)["row_key"]) == ["a", "b"]
    assert list(read_table(out, prefer_parquet=False)["row_key"]) == ["a", "b"]
    assert path.read_bytes() == whole + b"c,2,ha"                  # a reader changes nothing


def test_read_table_and_rows_read_the_same_complete_lines(out, monkeypatch):
    written(out, result("a", seed=0), result("b", seed=1))
    path = out / CSV_NAME
    path.write_bytes(path.read_bytes() + b"c,")
    table = StudyTable(out)
    assert list(read_table(out, prefer_parquet=False)["row_key"]) == [r["row_key"] for r in table.rows()]
    seen = []                                                       # one rule, one function, for both
    monkeypatch.setattr(ST, "complete_lines", lambda p: seen.append(p) or b"row_key,seed\nz,9\n")
    assert [r["row_key"] for r in table.rows()] == ["z"]
    assert list(read_table(out, prefer_parquet=False)["row_key"]) == ["z"]
    assert seen == [path, path]


def test_read_table_of_a_header_still_being_written_is_empty(out):
    out.mkdir()
    (out / CSV_NAME).write_bytes(b"row_key,se")
    df = read_table(out)
    assert df.empty and list(df.columns) == []


# ---------------------------------------------------------------- one writer
def test_a_second_writer_is_refused_until_the_first_closes(out):
    first = StudyTable(out, lock=True)
    try:
        assert (out / LOCK_NAME).read_text() == f"{os.getpid()}\n"
        with pytest.raises(StudyBusy) as info:
            StudyTable(out, lock=True)
        assert isinstance(info.value, OSError)
        assert str(info.value).startswith(f"{out} is being written by another study now")
        assert StudyTable(out).rows() == []                         # a reader takes no lock
    finally:
        first.close()
    second = StudyTable(out, lock=True)                             # free again
    second.close()


def test_close_twice_is_harmless_and_frees_the_lock(out):
    t = written(out, result("a"))
    t.close()
    written(out, result("b"))
    assert StudyTable(out).keys() == {"a", "b"}


# ---------------------------------------------------------------- the Parquet file
def test_the_parquet_file_waits_for_close_within_parquet_every(out, no_parquet_while_running):
    t = StudyTable(out, lock=True)
    t.append(result("a", seed=0))
    t.append(result("b", seed=1))
    assert not (out / PARQUET_NAME).exists()
    t.close()
    df = read_table(out)
    assert (out / PARQUET_NAME).exists() and list(df["row_key"]) == ["a", "b"]


def test_the_parquet_file_is_rewritten_after_parquet_every_seconds(out, monkeypatch):
    import pandas as pd
    monkeypatch.setattr(ST, "PARQUET_EVERY", 0.0)                   # every row is past the limit
    t = StudyTable(out, lock=True)
    t.append(result("a", seed=0))
    assert list(pd.read_parquet(out / PARQUET_NAME)["row_key"]) == ["a"]
    t.append(result("b", seed=1))
    assert list(pd.read_parquet(out / PARQUET_NAME)["seed"]) == [0, 1]
    t.close()


def test_a_writer_reopened_after_a_kill_brings_the_parquet_file_up_to_date(out):
    out.mkdir()
    (out / CSV_NAME).write_text("row_key,seed\na,0\nb,1\n")        # the lines of a killed study, no Parquet
    StudyTable(out).close()                                          # a reader writes nothing
    assert not (out / PARQUET_NAME).exists()
    StudyTable(out, lock=True).close()
    import pandas as pd
    assert list(pd.read_parquet(out / PARQUET_NAME)["row_key"]) == ["a", "b"]


# ---------------------------------------------------------------- read_table
def test_read_table_of_a_folder_without_rows_is_empty(out):
    assert read_table(out).empty                                    # no folder at all
    StudyTable(out)
    assert read_table(out).empty                                    # a folder, no CSV
    (out / CSV_NAME).write_bytes(b"")
    df = read_table(out)
    assert df.empty and list(df.columns) == []


def test_read_table_keeps_text_columns_as_text(out, no_parquet_while_running):
    written(out, result("a", label="007", worker="", seed=3, **{"kpi.makespan": 12.5}),
            result("b", label="1e3", worker="host:1", seed=4, **{"kpi.makespan": 9}))
    assert {"label", "worker"} <= set(ST.TEXT_COLUMNS)
    for prefer in (False, True):                                    # the CSV, then the Parquet file
        df = read_table(out, prefer_parquet=prefer)
        assert list(df["label"]) == ["007", "1e3"]                  # not 7 and 1000.0
        assert list(df["worker"]) == ["", "host:1"]                 # not NaN
        assert list(df["seed"]) == [3, 4] and list(df["kpi.makespan"]) == [12.5, 9.0]


def test_read_table_takes_the_parquet_file_only_when_it_is_up_to_date(out):
    written(out, result("a", seed=0))                               # CSV and Parquet: one row
    csv_path, pq_path = out / CSV_NAME, out / PARQUET_NAME
    csv_path.write_text("row_key,seed\na,0\nb,1\n")                # the CSV gets a row the Parquet lacks
    t = pq_path.stat().st_mtime
    os.utime(csv_path, (t - 10, t - 10))                            # CSV older: the Parquet is up to date
    assert list(read_table(out)["row_key"]) == ["a"]
    assert list(read_table(out, prefer_parquet=False)["row_key"]) == ["a", "b"]
    os.utime(csv_path, (t + 10, t + 10))                            # CSV newer: the Parquet lags
    assert list(read_table(out)["row_key"]) == ["a", "b"]


# ---------------------------------------------------------------- manifest, products, plans
def test_the_manifest_names_the_study_and_its_row_keys(out):
    study = parse_study({"study": {"name": "tiny", "products": [str(DATA / "hard_disk_drive.csv")],
                                   "planner": "greedy", "seeds": [0], "history": False}})
    StudyTable(out).write_manifest(study, ["k1", "k2", "k3"])
    doc = json.loads((out / MANIFEST).read_text())
    assert doc == {"study": "tiny", "planner": "greedy", "products": ["hard_disk_drive"],
                   "rows": 3, "row_keys": ["k1", "k2", "k3"]}


def test_products_are_kept_under_their_sha256(out, mini_bytes):
    other = mini_bytes.replace(b"base", b"frame")
    t = StudyTable(out)
    t.save_products([("mini", mini_bytes), ("other", other), ("mini again", mini_bytes)])
    sha = hashlib.sha256(mini_bytes).hexdigest()
    assert sorted(p.name for p in (out / PRODUCTS_DIR).iterdir()) == sorted(
        f"{hashlib.sha256(d).hexdigest()}.csv" for d in (mini_bytes, other))
    assert read_product_csv(out, sha) == mini_bytes
    assert read_product_csv(out, hashlib.sha256(other).hexdigest()) == other
    assert read_product_csv(out, hashlib.sha256(b"never saved").hexdigest()) is None


def test_read_plan_of_a_row_without_a_plan_is_a_missing_file(out):
    StudyTable(out)
    with pytest.raises(FileNotFoundError):
        read_plan(out, "no-such-row")
