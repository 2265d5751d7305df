"""Tables: reading a user's data table (CSV, or a pandas pickle through the `data` extra) as rows of strings,
and writing aligned plain-text and markdown tables (every command's output). Imports no numpy."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.textfile import read_text


def _cell(value: object) -> str:
    """A table cell as text: missing values (None, NaN) become ""."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return str(value).strip()


def read_table(
    path: Path, error: type[PedirlError], kind: str
) -> tuple[list[str], list[tuple[str, dict[str, str]]]]:
    """(columns, rows) of a .csv file or a pandas pickle (.pkl); `error` naming the file on failure.

    Each row is (where, {column: text}): where is "file:line" (CSV) or "file: row N" (pickle, 0-based).

    A pickle is loaded with the restricted unpickler of core.comdem (no code runs; foreign classes refused).
    The first CSV column is kept under its header ("" for an unnamed index column).
    """
    suffix = path.suffix.lower()
    if suffix == ".csv":
        text = read_text(path, error, kind, encoding="utf-8-sig")
        reader = csv.reader(io.StringIO(text))
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise error(f"{path}: empty file (expected a header row)") from None
        rows = []
        for row in reader:
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) != len(header):
                raise error(f"{path}:{reader.line_num}: expected {len(header)} columns, got {len(row)}")
            rows.append((f"{path}:{reader.line_num}", {h: c.strip() for h, c in zip(header, row, strict=True)}))
        return header, rows
    if suffix == ".pkl":
        import pandas as pd  # load_frame has checked that pandas is there

        from pedirl_ros.core.comdem import load_frame

        frame = load_frame(path, error, kind)
        if not isinstance(frame, pd.DataFrame):
            raise error(f"{path}: expected a pandas DataFrame, got {type(frame).__name__}")
        header = [str(c) for c in frame.columns]
        rows = [(f"{path}: row {i}", {str(k): _cell(v) for k, v in record.items()})
                for i, record in enumerate(frame.to_dict("records"))]
        return header, rows
    raise error(f"{path}: unknown table format {suffix or '(no extension)'!r}; use .csv or .pkl")


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def format_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """Columns aligned (numbers right, text left), a rule under the header."""
    cells = [[str(c) for c in header]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    numeric = [all(_is_number(r[i]) for r in cells[1:]) and len(cells) > 1 for i in range(len(header))]

    def line(row: list[str]) -> str:
        return "  ".join(c.rjust(w) if num else c.ljust(w) for c, w, num in zip(row, widths, numeric, strict=True))

    out = [line(cells[0]), "  ".join("-" * w for w in widths)]
    out += [line(r) for r in cells[1:]]
    return "\n".join(s.rstrip() for s in out)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """GitHub markdown table."""
    lines = ["| " + " | ".join(str(h) for h in header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(map(str, row)) + " |" for row in rows]
    return "\n".join(lines)
