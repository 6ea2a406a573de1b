"""Tests of hrc_core.csv_dialect: how a CSV file is written (encoding, separator, decimal mark), as
European Excel saves it, and the text the CSV reader then parses."""
from __future__ import annotations

import csv
import io
import re

import pytest

from hrc_core.csv_dialect import Dialect, sniff

EXCEL = "(as European Excel saves CSV files)."


def cells(d: Dialect) -> list[list[str]]:
    return list(csv.reader(io.StringIO(d.text, newline=""), delimiter=d.delimiter))


# ---------------------------------------------------------------- plain files
def test_a_utf8_comma_file_is_read_as_it_is_with_no_note():
    data = b"id,name,weight\n1,base,2.5\n2,cover,1\n"
    d = sniff(data)
    assert isinstance(d, Dialect)
    assert (d.text, d.delimiter, d.note) == (data.decode(), ",", "")
    text, delimiter, note = d                                   # a named tuple
    assert (text, delimiter, note) == (d.text, ",", "")


def test_a_utf8_bom_is_dropped_and_needs_no_note():
    d = sniff(b"\xef\xbb\xbfid,name\n1,b\xc3\xa9se\n")
    assert d.text == "id,name\n1,b\u00e9se\n" and d.note == ""
    assert cells(d)[0] == ["id", "name"]                        # the BOM is not glued to the first name


def test_in_a_comma_file_a_comma_is_a_separator_never_a_decimal_mark():
    d = sniff(b"a,b\n1,5\n")
    assert d.text == "a,b\n1,5\n" and cells(d) == [["a", "b"], ["1", "5"]]


@pytest.mark.parametrize("data", [b"", b"id\n1\n2\n", b"\n\n"])
def test_a_header_without_any_separator_is_read_as_commas(data):
    d = sniff(data)
    assert (d.text, d.delimiter, d.note) == (data.decode(), ",", "")


# ---------------------------------------------------------------- encodings
def test_windows_1252_text_is_decoded_and_said():
    data = "id,name\n1,caf\u00e9 \u20ac\n".encode("cp1252")        # é and € as Windows-1252 bytes
    with pytest.raises(UnicodeDecodeError):
        data.decode("utf-8")
    d = sniff(data)
    assert d.text == "id,name\n1,caf\u00e9 \u20ac\n" and d.delimiter == ","
    assert d.note == f"Read as Windows-1252 text (not UTF-8) {EXCEL}"


@pytest.mark.parametrize("byte", [0x81, 0x8D, 0x8F, 0x90, 0x9D])
def test_bytes_neither_utf8_nor_windows_1252_raise_where_they_are(byte):
    data = b"id,name\n1," + bytes([byte]) + b"\n"
    with pytest.raises(UnicodeDecodeError) as info:
        sniff(data)
    assert info.value.start == data.index(bytes([byte]))        # the CSV reader names its line from this


@pytest.mark.parametrize("data", ["id,name\n1,a\n".encode("utf-16"),                  # with its BOM
                                  b"\xfe\xff" + "id,name\n".encode("utf-16-be")])
def test_utf16_is_refused_not_read_as_windows_1252(data):
    # b"\xff\xfe" is valid Windows-1252 ("\u00ff\u00fe"): without the check it would be read as gibberish
    with pytest.raises(UnicodeDecodeError) as info:
        sniff(data)
    assert info.value.encoding == "utf-16"
    assert "CSV UTF-8" in info.value.reason


# ---------------------------------------------------------------- separators
def test_a_semicolon_file_with_decimal_commas_is_read_as_points():
    data = b'id;weight;size;name\r\n1;1,5;-2,25;base\r\n2;"3,5";10;cover\r\n'
    d = sniff(data)
    assert d.delimiter == ";"
    assert d.text == 'id;weight;size;name\r\n1;1.5;-2.25;base\r\n2;"3.5";10;cover\r\n'
    assert d.note == f"Read as semicolon-separated, decimal commas read as points {EXCEL}"
    body = cells(d)[1:]
    assert [[float(v) for v in row[1:3]] for row in body] == [[1.5, -2.25], [3.5, 10.0]]


def test_neighbouring_decimal_cells_are_all_turned():
    d = sniff(b"a;b;c;d;e\n1,5;2,5;3,5;4,5;5,5\n")
    assert cells(d)[1] == ["1.5", "2.5", "3.5", "4.5", "5.5"]


def test_a_decimal_comma_is_turned_at_the_end_of_a_file_without_newline():
    d = sniff(b"a;b\n7;0,25")
    assert cells(d)[1] == ["7", "0.25"]


@pytest.mark.parametrize("cell", ["x,y", "1,2,3", "a 1,5", "1,5 mm", "1,", ",5"])
def test_in_a_semicolon_file_text_with_commas_is_left_alone(cell):
    d = sniff(f"id;name;w\n1;{cell};2,5\n".encode())
    assert cells(d)[1] == ["1", cell, "2.5"]


def test_a_semicolon_file_without_decimal_commas_says_only_its_separator():
    d = sniff(b"id;name\n1;base\n")
    assert d.text == "id;name\n1;base\n"
    assert d.note == f"Read as semicolon-separated {EXCEL}"


def test_windows_1252_and_semicolons_are_both_said():
    d = sniff("id;name;w\n1;caf\u00e9;0,5\n".encode("cp1252"))
    assert cells(d)[1] == ["1", "caf\u00e9", "0.5"]
    assert d.note == ("Read as Windows-1252 text (not UTF-8), semicolon-separated, "
                      f"decimal commas read as points {EXCEL}")


def test_a_tab_file_is_said_and_its_commas_left():
    # only semicolon files get their decimal commas turned (the Dialect's docstring)
    d = sniff(b"id\tweight\n1\t1,5\n")
    assert d.delimiter == "\t" and d.text == "id\tweight\n1\t1,5\n"
    assert d.note == f"Read as tab-separated {EXCEL}"
    assert cells(d) == [["id", "weight"], ["1", "1,5"]]


def test_the_separator_is_the_header_s_most_frequent_one():
    assert sniff(b"a;b;c\n1,5;2;3\n").delimiter == ";"
    assert sniff(b"a,b,c\n1;2;3;4;5\n").delimiter == ","          # the header decides, not the rows
    assert sniff(b"a\tb\tc;d\n1\t2\t3;4\n").delimiter == "\t"


def test_blank_lines_before_the_header_are_skipped():
    d = sniff(b"\n  \n\nid;w\n1;0,5\n")
    assert d.delimiter == ";" and d.text.endswith("1;0.5\n")


def test_a_tie_goes_to_the_comma():
    d = sniff(b"a,b;c\n1,2;3\n")
    assert (d.delimiter, d.note, d.text) == (",", "", "a,b;c\n1,2;3\n")


def test_a_quoted_text_cell_keeps_its_commas():
    d = sniff(b'id;name;w\n1;"M4;2,5;long";0,5\n')
    assert cells(d)[1] == ["1", "M4;2,5;long", "0.5"]


@pytest.mark.parametrize("text, expected", [
    ('1;"a;1,5"\n', ["1", "a;1,5"]),                        # a separator inside quotes
    ('1;"2,5;3,5"\n', ["1", "2,5;3,5"]),
    ('1;"say ""2,5"""\n', ["1", 'say "2,5"']),               # a doubled quote inside quotes
    ('1;"""2,5"""\n', ["1", '"2,5"']),
    ('1;"x\n2,5"\n', ["1", "x\n2,5"]),                       # a newline inside quotes
    ('1;"x\r\n2,5;y"\r\n', ["1", "x\r\n2,5;y"]),
])
def test_a_cell_is_split_where_the_csv_module_splits_it(text, expected):
    d = sniff(f"id;name\n{text}".encode())
    assert cells(d)[1] == expected
    assert d.note == f"Read as semicolon-separated {EXCEL}"       # nothing was turned


def test_only_whole_number_cells_quoted_or_not_are_turned_and_the_rest_kept_byte_for_byte():
    data = 'a;b;c;d\r\n"2,5";"x;2,5";2,5;"M4;2,5;long"\r\n"y\n1,5";1,5;"";-0,5'
    d = sniff(data.encode())
    assert d.text == 'a;b;c;d\r\n"2.5";"x;2,5";2.5;"M4;2,5;long"\r\n"y\n1,5";1.5;"";-0.5'
    assert "decimal commas read as points" in d.note


@pytest.mark.parametrize("text", [
    'a;b\n1;"x;2,5\n3;4,5\n',                                # a quote never closed: the rest is one text cell
    'a;b\n1;x"2,5\n',                                        # a quote inside an unquoted cell is a character
    'a;b\n1;"x"2,5;3,5\n',                                   # text after a closing quote joins the cell
    'a;b\r1,5;2,5\r3;4\r',                                  # old Mac line ends
    'a;b\n\n1,5;;\n;\n',                                     # blank lines and empty cells
])
def test_the_cells_are_the_csv_module_s_with_decimal_points(text):
    def split(t):
        return list(csv.reader(io.StringIO(t, newline=""), delimiter=";"))
    turned = [[v.replace(",", ".") if re.fullmatch(r"-?\d+,\d+", v) else v for v in row] for row in split(text)]
    assert cells(sniff(text.encode())) == turned
