"""Reading a study's record directory (what `serve --study` wrote, or a copy someone sent) for
`vlmnav-app report DIR`: bounded, and safe on damaged files, as the console's `report` is
(console/report.py, vlmnav_app/jsonl.py).

- `study.json` must be one JSON object no larger than `StudyFileLimits.study_bytes`: a list,
  a string, nesting 200,000 deep, a FIFO, a device or a symlink to one, or a huge file is one
  `UserError` line (exit 2), checked before it is opened (a FIFO is never opened);
- a participant's `participant.json` is read only if it is a regular file no larger than
  `StudyFileLimits.participant_bytes` (a 1 GiB sparse file is refused by its size, unread) and
  is an object; otherwise it is skipped and counted;
- `decisions.jsonl` goes through jsonl.py (torn, garbled, over-long lines skipped and counted),
  and a line whose fields do not have their types (`participant` a list, int or null;
  `human_choice` or `probe` a list; an angle a string; ...) is skipped and counted too;
- at most `StudyFileLimits.max_participants` participant folders are read (the rest counted);
- an episode block's results are the `episodes.jsonl` lines with `kind = "episode"`
  (baseline.py); one whose fields lack their types is skipped and counted.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, decision_is_well_formed, read_jsonl
from vlmnav_app.errors import UserError
from vlmnav_app.jsonl import JsonlLimits, check_readable, parse_object

from .participant import PARTICIPANT_FILE

STUDY_FILE = "study.json"


@dataclass(frozen=True)
class StudyFileLimits:
    study_bytes: int = 1024**2  # the protocol as run: a few KB
    participant_bytes: int = 64 * 1024  # code, order, times: under 1 KB
    max_participants: int = 10_000


DEFAULT_LIMITS = StudyFileLimits()


@dataclass
class StudyData:
    directory: Path
    study: dict
    decisions: list[dict]
    participants: list[dict]
    bad_lines: int = 0  # damaged decision lines and participant files, skipped
    skipped_folders: int = 0  # participant folders past max_participants
    episodes: list[dict] = field(default_factory=list)  # episode blocks' result lines (baseline.py)


def is_study(directory: Path) -> bool:
    """A study directory has a study.json (whatever it is: a damaged one is reported as such)."""
    return os.path.lexists(Path(directory) / STUDY_FILE)


def load_study(directory: Path, limits: StudyFileLimits = DEFAULT_LIMITS) -> StudyData:
    directory = Path(directory)
    study = read_json_object(directory / STUDY_FILE, limits.study_bytes)
    if study is None:
        raise UserError(f"{directory / STUDY_FILE}: not a study file (expected one JSON object, as "
                        "`serve --study` writes)")
    data = StudyData(directory, study, [], [])
    try:
        folders = sorted(p for p in directory.iterdir() if p.is_dir() and not p.is_symlink())
    except OSError as error:
        raise UserError(f"{directory}: cannot be listed ({error.strerror})") from None
    data.skipped_folders = max(0, len(folders) - limits.max_participants)
    for folder in folders[:limits.max_participants]:
        _load_participant(folder, data, limits)
    return data


def _load_participant(folder: Path, data: StudyData, limits: StudyFileLimits) -> None:
    if os.path.lexists(folder / PARTICIPANT_FILE):
        try:
            participant = read_json_object(folder / PARTICIPANT_FILE, limits.participant_bytes)
        except UserError:  # a device, a FIFO, too large: this participant's file only
            participant = None
        if participant is None:
            data.bad_lines += 1
        else:
            data.participants.append(participant)
    if os.path.lexists(folder / DECISIONS_FILE):
        try:
            rows, damaged = read_jsonl(folder / DECISIONS_FILE)
        except UserError:
            rows, damaged = [], 1
        study_rows = [r for r in rows if "participant" in r]
        well_formed = [r for r in study_rows if study_decision_is_well_formed(r)]
        data.decisions.extend(well_formed)
        data.bad_lines += damaged + len(study_rows) - len(well_formed)
    if os.path.lexists(folder / EPISODES_FILE):
        try:
            rows, damaged = read_jsonl(folder / EPISODES_FILE)
        except UserError:
            rows, damaged = [], 1
        study_rows = [r for r in rows if r.get("kind") == "episode"]  # a decision block's lines: not results
        well_formed = [r for r in study_rows if episode_line_is_well_formed(r)]
        data.episodes.extend(well_formed)
        data.bad_lines += damaged + len(study_rows) - len(well_formed)


def read_json_object(path: Path, max_bytes: int) -> dict[str, Any] | None:
    """The file's JSON object, or None if it holds anything else (a list, a string, bad JSON,
    nesting too deep). Raises UserError for what is no file to read or larger than `max_bytes`
    (checked before opening, so a FIFO is never opened and a huge file never read)."""
    if not check_readable(path, JsonlLimits(max_file_bytes=max_bytes)):
        raise UserError(f"{path}: no such file")
    try:
        with open(path, "rb") as handle:
            raw = handle.read(max_bytes + 1)  # a file that grew since the check is still bounded
    except OSError as error:
        raise UserError(f"{path}: cannot be read ({error.strerror})") from None
    if len(raw) > max_bytes:
        raise UserError(f"{path}: larger than the {max_bytes:,} bytes it may have")
    return parse_object(raw)


# -- the shape of a study decision line: the fields the report reads, with their types -------


def _int_or_none(value: Any) -> bool:
    return value is None or (isinstance(value, int) and not isinstance(value, bool))


def _text_or_none(value: Any) -> bool:
    return value is None or isinstance(value, str)


def _time(value: Any) -> bool:
    return value is None or (isinstance(value, (int, float)) and not isinstance(value, bool)
                             and math.isfinite(value) and 0 <= value < 1e11)


def study_decision_is_well_formed(row: Mapping[str, Any]) -> bool:
    """The console's decision checks (choices, angles, goal, pose, ...) and the study's own
    fields; a line that fails is skipped and counted."""
    return (
        decision_is_well_formed(row)
        and isinstance(row.get("participant"), str) and bool(row["participant"])
        and all(_int_or_none(row.get(key)) for key in ("participant_number", "probe", "item", "episode", "step"))
        and all(_text_or_none(row.get(key)) for key in ("block", "condition", "scene", "session"))
        and _time(row.get("time"))
        and isinstance(row.get("vlm_visible_before_choice", False), (bool, type(None)))
    )


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def episode_line_is_well_formed(row: Mapping[str, Any]) -> bool:
    """An episode block's result line (baseline.py): the fields the report reads, typed."""
    return (
        isinstance(row.get("participant"), str) and bool(row["participant"])
        and isinstance(row.get("block"), str) and isinstance(row.get("outcome"), str)
        and isinstance(row.get("item"), int) and not isinstance(row.get("item"), bool)
        and _int_or_none(row.get("participant_number"))
        and _text_or_none(row.get("eval_episode_id")) and _text_or_none(row.get("scene"))
        and isinstance(row.get("success"), (bool, type(None)))
        and all(_number(row.get(key)) for key in ("spl", "path_length_m"))
        and isinstance(row.get("steps"), int) and not isinstance(row.get("steps"), bool)
    )
