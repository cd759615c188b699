"""Every CSV the product writes goes through here, so that no cell can be a spreadsheet formula.

A typed goal, a participant code, a scene or model name reaches a CSV cell as it was typed. A
spreadsheet that opens the file runs a cell beginning with ``=``, ``+``, ``-`` or ``@`` as a
formula (``=HYPERLINK(...)`` sends data elsewhere; DDE payloads start programs), and a leading
tab or carriage return can hide such a start. OWASP's rule: such a text cell gets a single
quote in front, which a spreadsheet shows as text and does not evaluate. The fullwidth forms
of the four signs are treated the same (some spreadsheets normalise them).

Numbers stay numbers: an int or float (a negative angle, -1 for STOP) is written as it is, and
so is a text cell that is just a decimal number ("-0.5", "+3", "1e-3"), which no spreadsheet
reads as anything but that number. A lone surrogate, which UTF-8 cannot hold, becomes U+FFFD.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from .utf8_text import utf8_text

FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r", "\uff1d", "\uff0b", "\uff0d", "\uff20")
_PLAIN_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")


def safe_cell(value: Any) -> Any:
    """A value for a CSV cell: None -> "", text that could start a formula -> "'" + text,
    anything else (numbers, booleans, other text) unchanged."""
    if value is None:
        return ""
    if isinstance(value, str):
        value = utf8_text(value)  # a lone surrogate cannot be written in UTF-8 (utf8_text.py)
        if value.startswith(FORMULA_STARTS) and not _PLAIN_NUMBER.fullmatch(value):
            return "'" + value
    return value


def safe_row(row: Mapping[str, Any]) -> dict[str, Any]:
    return {key: safe_cell(value) for key, value in row.items()}


def write_csv(path: Path | str, columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> int:
    """Write `rows` (dicts; keys outside `columns` are an error) under a header of `columns`,
    every cell through `safe_cell`. Returns the number of rows written."""
    count = 0
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(columns))
        writer.writeheader()
        for row in rows:
            writer.writerow(safe_row(row))
            count += 1
    return count
