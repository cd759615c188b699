"""SIGTERM (`kill PID`, what supervisors send) and SIGHUP (a closed terminal) end `vlmnav-app
serve` the way Ctrl-C does: the open episode's summary line is written before the process exits.
Before, only SIGINT wrote it; the other two ended the process at once and the line was lost."""

from __future__ import annotations

import re
import signal
import time

import pytest
from playwright.sync_api import TimeoutError as PlaywrightTimeout

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.core.recorder import DECISIONS_FILE, EPISODES_FILE, read_jsonl
from vlmnav_app.testing.console import ConsoleProcess

from .conftest import clean_env

browser_only = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
NUMBER = re.compile(r"^[1-9]\d*$")


def choose_one_action(page, decisions) -> None:
    """Click an offered number (manual mode: a recorded decision) and wait for its line."""
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and not (decisions.exists() and decisions.read_bytes().count(b"\n")):
        buttons = page.get_by_role("button").filter(has_text=re.compile(r"^[1-9]"))
        try:
            for index in range(buttons.count()):
                if NUMBER.match(buttons.nth(index).inner_text(timeout=2000).strip()):
                    buttons.nth(index).click(timeout=2000)
                    break
        except PlaywrightTimeout:  # the buttons are rebuilt after each step: look again
            pass
        page.wait_for_timeout(500)
    assert decisions.exists() and decisions.read_bytes().count(b"\n") >= 1, "no decision was recorded"


@browser_only
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP], ids=["SIGTERM", "SIGHUP"])
def test_stop_signal_writes_the_open_episode_line(tmp_path, signum):
    record = tmp_path / "rec"
    args = ["--port", "0", "--vlm", "oracle", "--mode", "manual", "--record", str(record), "--scene", "compact_flat"]
    with ConsoleProcess(args, tmp_path / "logs", env=clean_env()) as console, headless_browser() as browser:
        page = new_page(browser)
        page.goto(console.url)
        wait_connected(page)
        page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)
        choose_one_action(page, record / DECISIONS_FILE)
        console.process.send_signal(signum)
        console.process.wait(30)
        stdout, stderr = console.output()
    assert "Traceback" not in stderr, stderr
    assert "stopping" in stdout, stdout
    episodes, bad = read_jsonl(record / EPISODES_FILE)
    assert bad == 0 and len(episodes) == 1, (episodes, stdout, stderr)
    assert episodes[0]["outcome"] == "abandoned" and episodes[0]["steps"] >= 1
