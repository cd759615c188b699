"""Participants are people (issue 27): a code in use is refused with one line; the same browser
with its code resumes at the decision it left after `kill -9` and a restart (losing at most the
decision in flight); arrival numbers continue from the folders on disk, so no participant's
folder is ever written into again."""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, wait_connected
from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl
from vlmnav_app.errors import UserError
from vlmnav_app.studies.roster import PARTICIPANT_FILE, Roster, browser_digest

from tests.conftest import wait_until
from tests.console.test_browser import text_input

STUDY = """
title = "People"
instructions = "Pick numbers."
decisions_per_episode = 4
[[blocks]]
name = "B"
condition = "blind"
reveal = false
episodes = [{ scene = "family_flat", goal = "sofa", seed = 3 }]
"""


# -- the roster, on its own ----------------------------------------------------------------------


def test_a_code_with_a_folder_is_refused_to_another_browser_and_numbers_continue_from_disk(tmp_path):
    (tmp_path / "p007-OLD").mkdir()
    (tmp_path / "p007-OLD" / PARTICIPANT_FILE).write_text(json.dumps({"browser": browser_digest("x" * 24)}))
    roster = Roster(tmp_path)
    saved = []
    claim = roster.claim("NEW", browser_digest("b" * 24), saved.append)
    assert claim.number == 8 and claim.directory.name == "p008-NEW" and saved == [claim]
    with pytest.raises(UserError, match="the code OLD is already in use") as refused:
        roster.claim("OLD", browser_digest("y" * 24), saved.append)
    assert "\n" not in str(refused.value)
    with pytest.raises(UserError, match="already in use"):  # no cookie: nobody can prove it is them
        roster.claim("OLD", None, saved.append)
    again = roster.claim("OLD", browser_digest("x" * 24), saved.append)
    assert again.number == 7 and again.saved is not None and len(saved) == 1


# -- a server that is killed and started again ---------------------------------------------------


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(study: Path, record: Path, port: int) -> subprocess.Popen:
    code = ("import sys; from vlmnav_app.cli import main; "
            f"sys.exit(main(['serve', '--study', {str(study)!r}, '--record', {str(record)!r}, '--port', '{port}']))")
    process = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = process.stdout.readline()
        if "VLMnav console: http://" in line:
            return process
        if process.poll() is not None:
            raise AssertionError(f"the study server exited: {line}{process.stdout.read()}")
    process.kill()
    raise AssertionError("the study server did not start")


def kill_9(process: subprocess.Popen) -> None:
    os.kill(process.pid, signal.SIGKILL)
    process.wait(10)


def start_with(page, url: str, code: str) -> None:
    page.goto(url, timeout=120_000)
    wait_connected(page)
    page.get_by_role("button", name="Start the study").wait_for(timeout=120_000)
    field = text_input(page, "Participant code")
    field.fill(code)
    field.press("Enter")
    time.sleep(1.0)  # the code's update reaches the server before the click
    page.get_by_role("button", name="Start the study").click()


def decisions(folder: Path) -> list[dict]:
    return read_jsonl(folder / DECISIONS_FILE)[0] if (folder / DECISIONS_FILE).exists() else []


def decide(page, folder: Path) -> None:
    before = len(decisions(folder))
    page.get_by_role("button", name=re.compile(r"^\d( \(VLM\))?$")).first.click(timeout=120_000)
    wait_until(lambda: len(decisions(folder)) == before + 1, "the decision's line", timeout_s=120)


@pytest.mark.browser
@pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)")
def test_kill_9_then_the_same_browser_resumes_and_no_code_or_folder_is_taken_twice(tmp_path):
    study, record, port = tmp_path / "study.toml", tmp_path / "records", free_port()
    study.write_text(STUDY)
    url = f"http://127.0.0.1:{port}/"
    process = serve(study, record, port)
    try:
        with headless_browser() as browser:
            alice = browser.new_context(viewport={"width": 1400, "height": 900}).new_page()
            other = browser.new_context(viewport={"width": 1400, "height": 900}).new_page()
            start_with(alice, url, "P-A")
            folder = record / "p001-P-A"
            alice.get_by_text("decision 1 of 4").wait_for(timeout=120_000)
            decide(alice, folder)
            decide(alice, folder)
            alice.get_by_text("decision 3 of 4").wait_for(timeout=120_000)
            completion = json.loads((folder / PARTICIPANT_FILE).read_text())["completion_code"]

            start_with(other, url, "P-A")  # the same code from another browser
            other.get_by_text("the code P-A is already in use").first.wait_for(timeout=60_000)
            assert other.get_by_role("button", name="Start the study").is_visible()

            kill_9(process)
            process = serve(study, record, port)
            start_with(alice, url, "P-A")  # the reload after the restart: same cookie, same code
            alice.get_by_text("decision 3 of 4").wait_for(timeout=120_000)
            start_with(other, url, "P-A")
            other.get_by_text("the code P-A is already in use").first.wait_for(timeout=60_000)
            start_with(other, url, "P-B")
            other.get_by_text("decision 1 of 4").wait_for(timeout=120_000)
            decide(alice, folder)
    finally:
        kill_9(process) if process.poll() is None else None
    rows = decisions(folder)
    assert [row["step"] for row in rows] == [0, 1, 2]  # nothing lost, nothing done twice
    # The resumed decision was made where the second one had left the agent.
    assert rows[2]["pose"] == pytest.approx(rows[1]["outcome"]["pose"], abs=1e-6)
    saved = json.loads((folder / PARTICIPANT_FILE).read_text())
    assert saved["number"] == 1 and saved["completion_code"] == completion and saved["resumed"] == 1
    assert sorted(p.name for p in record.iterdir() if p.is_dir()) == ["p001-P-A", "p002-P-B"]
