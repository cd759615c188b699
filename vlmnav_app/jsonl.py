"""Writing JSON-lines files (`dumps_line`, the one encoder of every line the product writes) and
reading the ones that come from outside (a copied recording, a run directory): every
damaged line is skipped and counted, what is read is bounded, and a file that cannot be read at
all is one `UserError` line.

What a damaged file can hold, and what happens to it here:
- a torn last line (a kill mid-write), bytes that are not UTF-8, a line that is a list, a
  number or null, nesting thousands deep (RecursionError), a 5,000-digit integer (ValueError):
  the line is skipped and counted;
- a line longer than `JsonlLimits.max_line_bytes`: skipped without being held in memory;
- a directory, a device or a FIFO under the file's name (a symlink to /dev/zero would be read
  forever): refused before it is opened;
- a file larger than `JsonlLimits.max_file_bytes`: refused.
"""

from __future__ import annotations

import json
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Iterator

from .errors import UserError
from .jsonsafe import json_safe
from .utf8_text import has_surrogates


@dataclass(frozen=True)
class JsonlLimits:
    max_file_bytes: int = 2 * 1024**3  # a recording of 100,000 decisions is about 1 GB
    max_line_bytes: int = 16 * 1024**2  # a decision line is a few KB (its prompts included)


DEFAULT_LIMITS = JsonlLimits()
_CHUNK = 1024**2


@dataclass
class JsonlContent:
    rows: list[dict[str, Any]]
    bad_lines: int = 0  # lines that were not one JSON object (torn, garbled, too long, ...)
    torn_tail: bool = False  # the last line had no newline (a write cut short)


def dumps_line(record: Any) -> str:
    """One JSON line (strict JSON, compact, ending in a newline) of `record` through `json_safe`:
    what eval's store, the episode writer and the console recorder append. UTF-8 as it reads;
    a line with a lone surrogate (outside text can hold one, see utf8_text.py) is written with
    escapes instead, which UTF-8 can carry and which read back to the same string."""
    safe = json_safe(record)
    line = json.dumps(safe, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    if has_surrogates(line):
        line = json.dumps(safe, separators=(",", ":"), allow_nan=False)
    return line + "\n"


def check_readable(path: Path, limits: JsonlLimits = DEFAULT_LIMITS) -> bool:
    """False when the file does not exist; raises UserError when it is no file to read."""
    try:
        info = os.stat(path)  # follows symlinks: a link to /dev/zero is a device
    except FileNotFoundError:
        return False
    except OSError as error:
        raise UserError(f"{path}: cannot be read ({error.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise UserError(f"{path}: is a directory, not a JSON-lines file")
    if not stat.S_ISREG(info.st_mode):
        raise UserError(f"{path}: not a regular file (a device or a pipe?)")
    if info.st_size > limits.max_file_bytes:
        raise UserError(f"{path}: {info.st_size:,} bytes, larger than the {limits.max_file_bytes:,} "
                        "a JSON-lines file may have here")
    return True


def read_jsonl_objects(path: str | os.PathLike, limits: JsonlLimits = DEFAULT_LIMITS) -> JsonlContent:
    """Every line of `path` that is one JSON object; a missing file is empty."""
    path = Path(path)
    content = JsonlContent(rows=[])
    if not check_readable(path, limits):
        return content
    try:
        with open(path, "rb") as handle:
            for raw, complete in _lines(handle, limits):
                if raw is None:  # longer than max_line_bytes: skipped unread
                    content.bad_lines += 1
                    continue
                if not raw.strip():
                    continue
                row = parse_object(raw) if complete else None  # a line without its newline was cut
                if row is None:
                    content.bad_lines += 1
                    content.torn_tail = not complete
                else:
                    content.rows.append(row)
    except OSError as error:
        raise UserError(f"{path}: cannot be read ({error.strerror})") from None
    return content


def parse_object(raw: bytes) -> dict[str, Any] | None:
    """One line -> a JSON object, or None for anything else."""
    try:
        value = json.loads(raw.decode("utf-8"))
    except (ValueError, RecursionError):  # bad JSON, not UTF-8, 5,000-digit integers, deep nesting
        return None
    return value if isinstance(value, dict) else None


def _lines(handle: BinaryIO, limits: JsonlLimits) -> Iterator[tuple[bytes | None, bool]]:
    """(line without its newline, whether it had one); an over-long line comes back as
    (None, True) once it has been skipped. Reads at most the file's size at opening plus one
    line, so a file that keeps growing while it is read still ends."""
    budget = os.fstat(handle.fileno()).st_size + limits.max_line_bytes
    while budget > 0:
        line = handle.readline(min(limits.max_line_bytes + 1, budget))
        if not line:
            return
        budget -= len(line)
        if line.endswith(b"\n"):
            yield line[:-1], True
        elif len(line) > limits.max_line_bytes:
            budget -= _skip_rest_of_line(handle, budget)
            yield None, True
        else:
            yield line, False  # the last line, cut short


def _skip_rest_of_line(handle: BinaryIO, budget: int) -> int:
    skipped = 0
    while skipped < budget:
        chunk = handle.readline(min(_CHUNK, budget - skipped))
        skipped += len(chunk)
        if not chunk or chunk.endswith(b"\n"):
            break
    return skipped
