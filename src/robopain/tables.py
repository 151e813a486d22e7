"""The one writer of robopain's result tables: Markdown (GitHub pipe tables) and CSV text.

Every table in a run's ``*.md`` and ``*.csv`` files, and in the docs tables generated from
result files, is written here, so they share one format: a header row, a ``|---|`` rule,
one line per row, cells already formatted as text by the caller (this module never rounds).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable, Mapping, Sequence
from typing import Any


def markdown_table(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    """The lines of a Markdown table: ``columns`` as its header, then each row's cells.

    Each row must have one cell per column; cells are written with ``str``.
    """
    columns = list(columns)
    lines = [_markdown_row(columns), "|" + "---|" * len(columns)]
    for number, row in enumerate(rows):
        cells = list(row)
        if len(cells) != len(columns):
            raise ValueError(f"table row {number} has {len(cells)} cells for {len(columns)} columns ({columns})")
        lines.append(_markdown_row(cells))
    return lines


def markdown_records(columns: Sequence[str], records: Iterable[Mapping[str, Any]], missing: str = "") -> list[str]:
    """:func:`markdown_table` of dict rows, one column per key in ``columns`` (``missing`` where a row has none)."""
    return markdown_table(columns, ([record.get(column, missing) for column in columns] for record in records))


def csv_text(columns: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A CSV document (``\\r\\n`` line ends, as the ``csv`` module writes them): the header, then the rows."""
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(columns)
    writer.writerows(rows)
    return buffer.getvalue()


def csv_records(columns: Sequence[str], records: Iterable[Mapping[str, Any]]) -> str:
    """:func:`csv_text` of dict rows: the keys in ``columns``, in that order; other keys are left out."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), extrasaction="ignore")
    writer.writeheader()
    writer.writerows(records)
    return buffer.getvalue()


def _markdown_row(cells: Sequence[Any]) -> str:
    return "| " + " | ".join(str(cell) for cell in cells) + " |"


def format_cell(value: Any) -> str:
    """A table cell from a value: floats to 4 significant digits, anything else with ``str``."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)
