"""`vlmnav-app report DIR` on damaged recordings: every damaged line is skipped and counted (the
rest is summarised and exported), and what cannot be read at all is one error line, at once.
Before, each of these ended in a traceback, or in reading /dev/zero until memory ran out."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, Recorder

from tests.conftest import run_cli

from .conftest import assert_one_line_error, clean_env

CANDIDATES = [{"number": 1, "theta": 0.5, "r": 1.0}, {"number": 2, "theta": -0.5, "r": 1.0}]
TIMEOUT_S = 60  # a hang (reading /dev/zero, a FIFO) fails here instead of running on


def decision(**changes) -> dict:
    row = {"scene": "flat", "method": "vlmnav", "backend": "oracle", "mode": "suggest",
           "goal": {"kind": "object", "text": "sofa"}, "pose": [1.0, 2.0, 0.5], "candidates": CANDIDATES,
           "vlm_choice": 1, "human_choice": 2, "vlm_theta": 0.5, "human_theta": -0.5,
           "agreed": False, "angle_difference_deg": 57.3, "outcome": {"collided": False}}
    row.update(changes)
    return row


@pytest.fixture
def record(tmp_path):
    """A good recording of two decisions and one episode."""
    recorder = Recorder(tmp_path / "rec", session_id="S1")
    for step in range(2):
        recorder.record_decision(decision(), episode=1, step=step, images={"raw": np.zeros((8, 8, 3), np.uint8)})
    recorder.record_episode({"episode": 1, "scene": "flat", "success": True, "steps": 2})
    return tmp_path / "rec"


def line(row) -> bytes:
    return json.dumps(row).encode() + b"\n"


DAMAGED_LINES = {
    "not UTF-8": b'{"scene": "\xff\xfe flat", "vlm_choice": 1}\n',
    "a list": b"[1, 2, 3]\n",
    "a number": b"42\n",
    "null": b"null\n",
    "a string": b'"decision"\n',
    "a string for the VLM's choice": line(decision(vlm_choice="two")),
    "a string for the angle": line(decision(angle_difference_deg="far")),
    "a string for the pose": line(decision(pose="here")),
    "a string for a candidate's angle": line(decision(candidates=[{"number": 1, "theta": "left"}])),
    "a string for the goal": line(decision(goal="sofa")),
    "NaN for the angle": line(decision(angle_difference_deg=math.nan)),
    "deep nesting": b'{"goal": ' + b"[" * 200_000 + b"]" * 200_000 + b"}\n",
    "a 5,000-digit integer": b'{"vlm_choice": ' + b"9" * 5000 + b"}\n",
    "a torn last line": b'{"scene": "flat", "vlm_ch',
}


@pytest.mark.parametrize("damage", list(DAMAGED_LINES), ids=list(DAMAGED_LINES))
def test_a_damaged_line_is_skipped_and_counted(record, tmp_path, damage):
    with open(record / DECISIONS_FILE, "ab") as handle:
        handle.write(DAMAGED_LINES[damage])
    export = tmp_path / "rows.csv"
    process = run_cli("report", str(record), "--export", str(export), env=clean_env(), timeout=TIMEOUT_S)
    assert process.returncode == 0, process.stderr[-3000:]
    assert "Traceback" not in process.stderr
    assert "2 decisions, 1 episode (" in process.stdout
    assert "(1 unreadable or malformed line(s) skipped" in process.stdout
    assert "top-1 agreement 0/2" in process.stdout
    assert export.read_text().count("\n") == 3  # the header and the two good rows


def test_damaged_episode_lines_are_skipped_and_counted(record):
    with open(record / EPISODES_FILE, "ab") as handle:
        handle.write(b"[true]\n\xff\n" + b'{"success": ' + b"1" * 5000 + b"}\n")
    process = run_cli("report", str(record), env=clean_env(), timeout=TIMEOUT_S)
    assert process.returncode == 0, process.stderr[-3000:]
    assert "2 decisions, 1 episode (1 successful)" in process.stdout
    assert "(3 unreadable or malformed line(s) skipped" in process.stdout


def replace_with_directory(path):
    path.unlink()
    path.mkdir()


def replace_with_dev_zero(path):
    path.unlink()
    path.symlink_to("/dev/zero")


def replace_with_fifo(path):
    path.unlink()
    os.mkfifo(path)


UNREADABLE = {
    "decisions.jsonl is a directory": (DECISIONS_FILE, replace_with_directory, "is a directory"),
    "decisions.jsonl links to /dev/zero": (DECISIONS_FILE, replace_with_dev_zero, "not a regular file"),
    "episodes.jsonl links to /dev/zero": (EPISODES_FILE, replace_with_dev_zero, "not a regular file"),
    "decisions.jsonl is a FIFO": (DECISIONS_FILE, replace_with_fifo, "not a regular file"),
}


@pytest.mark.parametrize("case", list(UNREADABLE), ids=list(UNREADABLE))
def test_a_file_that_cannot_be_read_is_one_error_line(record, case):
    name, damage, words = UNREADABLE[case]
    damage(record / name)
    process = run_cli("report", str(record), env=clean_env(), timeout=TIMEOUT_S)
    assert_one_line_error(process, name, words)


def test_an_over_long_line_is_skipped_without_being_held(tmp_path):
    from vlmnav_app.jsonl import JsonlLimits, read_jsonl_objects

    path = tmp_path / "lines.jsonl"
    path.write_bytes(b'{"a": 1}\n{"long": "' + b"x" * 5000 + b'"}\n{"b": 2}\n{"c": 3')
    content = read_jsonl_objects(path, JsonlLimits(max_line_bytes=1000))
    assert content.rows == [{"a": 1}, {"b": 2}] and content.bad_lines == 2 and content.torn_tail


def test_a_file_over_the_size_cap_is_one_error(tmp_path):
    from vlmnav_app.errors import UserError
    from vlmnav_app.jsonl import JsonlLimits, read_jsonl_objects

    path = tmp_path / "lines.jsonl"
    path.write_bytes(b'{"a": 1}\n' * 100)
    with pytest.raises(UserError, match="larger than"):
        read_jsonl_objects(path, JsonlLimits(max_file_bytes=500))
