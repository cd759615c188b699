"""`kill -9` of a recording `vlmnav-app serve` while a browser keeps choosing actions in manual
mode (human and VLM both choose, so every step is recorded): what was recorded before the step
in flight is intact, `vlmnav-app report` reads it, and a new session appending to the same
directory is not damaged by a torn last line."""

from __future__ import annotations

import json
import re
import threading
import time

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.core.recorder import DECISIONS_FILE, Recorder, read_jsonl
from vlmnav_app.testing.console import ConsoleProcess

from tests.conftest import run_cli

from .conftest import clean_env

browser_only = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
DECISIONS_BEFORE_KILL = 4
NUMBER = re.compile(r"^\d+$")


def newline_count(path) -> int:
    return path.read_bytes().count(b"\n") if path.exists() else 0


def keep_choosing(page, stop: threading.Event) -> int:
    """Click offered action numbers (not 0, the turn-around) until `stop`; returns the clicks."""
    clicks = 0
    while not stop.is_set():
        buttons = page.get_by_role("button").filter(has_text=re.compile(r"^[1-9]"))
        try:
            for index in range(buttons.count()):
                if NUMBER.match(buttons.nth(index).inner_text(timeout=1000).strip()):
                    buttons.nth(index).click(force=True, timeout=1000)
                    clicks += 1
                    break
        except Exception:  # the page dies with the server: that is the point
            if stop.is_set():
                break
        time.sleep(0.02)
    return clicks


def check_intact(record) -> list[dict]:
    """Every complete line parses and names images that exist; at most the last line is torn."""
    data = (record / DECISIONS_FILE).read_bytes()
    lines = data.split(b"\n")
    complete, tail = lines[:-1], lines[-1]  # tail: b"" unless the kill tore the last line
    rows = [json.loads(line) for line in complete if line.strip()]
    for row in rows:
        for name in row["images"].values():
            assert (record / name).stat().st_size > 0, name
    if tail:
        with pytest.raises(json.JSONDecodeError):
            json.loads(tail)
    return rows


@browser_only
def test_kill_minus_9_of_serve_mid_recording(tmp_path):
    record = tmp_path / "rec"
    decisions = record / DECISIONS_FILE
    args = ["--port", "0", "--vlm", "oracle", "--mode", "manual", "--record", str(record), "--scene", "compact_flat"]
    with ConsoleProcess(args, tmp_path / "logs", env=clean_env()) as console, headless_browser() as browser:
        page = new_page(browser)
        page.goto(console.url)
        wait_connected(page)
        page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)
        stop = threading.Event()
        # Playwright's sync API belongs to this thread: click here, watch the file from a thread.
        killed = threading.Event()

        def kill_when_recorded() -> None:
            deadline = time.monotonic() + 90
            while time.monotonic() < deadline and newline_count(decisions) < DECISIONS_BEFORE_KILL:
                time.sleep(0.01)
            console.kill()  # SIGKILL from this (separate) process while clicks keep coming
            killed.set()
            stop.set()

        watcher = threading.Thread(target=kill_when_recorded, daemon=True)
        watcher.start()
        clicks = keep_choosing(page, stop)
        watcher.join(100)
        assert killed.is_set()
        assert console.process.returncode == -9
    rows = check_intact(record)
    assert len(rows) >= DECISIONS_BEFORE_KILL and clicks >= len(rows)
    steps = [row["step"] for row in rows if row["episode"] == rows[0]["episode"]]
    assert steps == list(range(len(steps)))  # nothing before the step in flight is missing

    report = run_cli("report", str(record), env=clean_env(), timeout=60)
    assert report.returncode == 0, report.stderr
    assert f"{len(rows)} decisions" in report.stdout


def test_a_torn_last_line_does_not_damage_the_next_session(tmp_path):
    """What a kill in the middle of a write leaves, then a new session appending."""
    record = tmp_path / "rec"
    first = Recorder(record, session_id="first")
    first.record_episode({"episode": 1, "steps": 1})
    with open(record / "episodes.jsonl", "ab") as handle:
        handle.write(b'{"schema": "vlmnav-console-episode/1", "session": "first", "epis')  # torn
    second = Recorder(record, session_id="second")
    second.record_episode({"episode": 1, "steps": 2})
    rows, bad = read_jsonl(record / "episodes.jsonl")
    assert [r["session"] for r in rows] == ["first", "second"] and bad == 1
