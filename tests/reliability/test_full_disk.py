"""A full disk while the console records (a real tmpfs of a few hundred KB, filled to the last
byte): the episode goes on, the user is told in the status line, no line that was reported
written is lost or torn, and recording picks up by itself once there is space again.

Before: the failed write raised out of the step, the status stayed "moving" and every choice
was refused until Reset; the piece of the line that fit stayed in the file, and the next
decision glued onto it, so it was lost although the recorder counted it as written."""

from __future__ import annotations

import errno
import json
import subprocess
import uuid

import numpy as np
import pytest

from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, IMAGES_DIR, Recorder, read_jsonl
from vlmnav_app.testing.console import console_app

DISK_BYTES = 512 * 1024


@pytest.fixture
def small_disk(tmp_path):
    """A real filesystem of DISK_BYTES (tmpfs; mounting needs root, as in CI's container)."""
    mount_point = tmp_path / f"disk-{uuid.uuid4().hex[:6]}"
    mount_point.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={DISK_BYTES}", "tmpfs", str(mount_point)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {done.stderr.strip()}")
    try:
        yield mount_point
    finally:
        subprocess.run(["umount", "-l", str(mount_point)], check=False)


def fill(disk) -> object:
    """Write a filler file until the filesystem refuses another byte; returns its path."""
    filler = disk / "filler"
    with open(filler, "wb", buffering=0) as handle:
        for size in (64 * 1024, 4096, 1):
            while True:
                try:
                    if handle.write(b"\0" * size) < size:
                        break
                except OSError as error:
                    assert error.errno == errno.ENOSPC
                    break
    return filler


def check_file(path, expected_lines: int) -> list[dict]:
    """Every byte of the file is whole lines that parse."""
    data = path.read_bytes()
    assert data.endswith(b"\n"), "a torn last line"
    rows = [json.loads(line) for line in data.splitlines()]
    assert len(rows) == expected_lines
    return rows


def test_recorder_leaves_no_torn_line_and_loses_nothing_reported(small_disk):
    recorder = Recorder(small_disk / "rec", session_id="S")
    big = {"prompt": "x" * 20_000}  # a line longer than any page's spare room: a write can tear it
    recorder.record_decision({"n": 0, **big}, episode=1, step=0, images={})
    decisions = small_disk / "rec" / DECISIONS_FILE
    size = decisions.stat().st_size
    filler = fill(small_disk)
    with pytest.raises(Exception):  # the kind is the recorder's business; the file is the point
        recorder.record_decision({"n": 1, **big}, episode=1, step=1, images={})
    assert decisions.stat().st_size == size, "the piece of the line that fit was left in the file"
    with pytest.raises(Exception):
        recorder.record_decision({"n": 1, **big}, episode=1, step=1, images={"raw": np.zeros((64, 64, 3), np.uint8)})
    assert not any((small_disk / "rec" / IMAGES_DIR).iterdir()), "a (partial) image of the failed step was left"
    assert recorder.decisions_written == 1
    filler.unlink()
    recorder.record_decision({"n": 2, **big}, episode=1, step=2, images={})
    rows = check_file(decisions, recorder.decisions_written)
    assert [row["n"] for row in rows] == [0, 2]


def test_a_full_disk_leaves_the_episode_usable(small_disk):
    record = small_disk / "rec"
    with console_app(mode="manual", record_dir=record, scene="compact_flat") as app:
        session = app.session

        def choose() -> None:
            steps = session.counters.steps
            numbers = [c.number for c in session.pending.candidates]
            number = max(numbers)  # a move where there is one, else the turn-around (0)
            assert app.choose(number).result(timeout=120) is True, session.message
            assert session.counters.steps == steps + 1
            assert session.status == "awaiting_human", (session.status, session.message)

        choose()
        choose()
        assert session.recorder.decisions_written == 2
        filler = fill(small_disk)
        choose()  # the write fails: the step still happens, and the user is told
        view = session.view()
        assert "recording paused" in view.message and "No space left on device" in view.message, view.message
        assert "\n" not in view.message
        choose()  # and the episode is not wedged: the next choice works too
        assert session.status == "awaiting_human"
        check_file(record / DECISIONS_FILE, 2)
        assert not list((record / IMAGES_DIR).glob("*.part"))

        filler.unlink()  # space is back: the next decision is recorded again
        choose()
        assert "recording resumed" in session.view().message and "recording paused" not in session.view().message
        rows = check_file(record / DECISIONS_FILE, session.recorder.decisions_written)
        assert [row["step"] for row in rows] == [0, 1, 4]
        for row in rows:
            for name in row["images"].values():
                assert (record / name).stat().st_size > 0
    episodes, bad = read_jsonl(record / EPISODES_FILE)  # closing wrote the open episode's line
    assert bad == 0 and [e["outcome"] for e in episodes] == ["abandoned"]
