"""The one table writer: Markdown pipe tables and CSV text."""

from __future__ import annotations

import csv
import io

import pytest

from robopain.tables import csv_records, csv_text, format_cell, markdown_records, markdown_table


def test_a_markdown_table_has_a_header_a_rule_and_a_line_per_row():
    assert markdown_table(("a", "b"), [(1, "x"), (2.5, "")]) == ["| a | b |", "|---|---|", "| 1 | x |", "| 2.5 |  |"]


def test_a_row_with_the_wrong_number_of_cells_is_named():
    with pytest.raises(ValueError, match=r"table row 1 has 1 cells for 2 columns"):
        markdown_table(("a", "b"), [(1, 2), (3,)])


def test_dict_rows_follow_the_columns_and_fill_what_is_missing():
    records = [{"b": 2, "a": 1, "extra": 9}, {"a": 3}]
    assert markdown_records(("a", "b"), records, missing="-")[2:] == ["| 1 | 2 |", "| 3 | - |"]
    assert list(csv.reader(io.StringIO(csv_records(("a", "b"), records)))) == [["a", "b"], ["1", "2"], ["3", ""]]


def test_csv_text_quotes_what_needs_quoting():
    text = csv_text(("name", "value"), [("a, b", 1), ('say "x"', 2)])
    assert list(csv.reader(io.StringIO(text))) == [["name", "value"], ["a, b", "1"], ['say "x"', "2"]]


def test_cells_keep_four_significant_digits_of_floats_only():
    assert [format_cell(v) for v in (0.123456, 12345.678, 7, "x")] == ["0.1235", "1.235e+04", "7", "x"]
