"""A canary GEMINI_API_KEY in the environment of a real `vlmnav-app serve` talking to the
loopback fake Gemini server, which answers some calls with a 401 whose body echoes the key and
others with answer text that quotes it. A browser steps the console with recording on. The
canary must not appear in any websocket frame the browser received, in the server's stdout
or stderr, or in any file of the record directory.

The check means something only if the key was sent and its echo came back: the test also
checks that the server saw the canary and that the recording holds the failed (auth) calls."""

from __future__ import annotations

import itertools
import re
import time

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl
from vlmnav_app.testing.console import ConsoleProcess
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply

from .conftest import CANARY, CANARY_TAIL, clean_env, first_valid_action, is_stop_question

pytestmark = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
STEPS = 5
CHOICE = re.compile(r"^\d+( \(VLM\))?$")


def echo_key_401(request) -> Reply:
    sent = request.headers.get("x-goog-api-key", "")
    message = f"API key not valid: {sent!r}. Please pass a valid API key (got {CANARY})"
    return Reply(status=401, body={"error": {"code": 401, "message": message, "status": "UNAUTHENTICATED",
                                             "details": [{"metadata": {"key": sent}}]}})


def echo_in_answer(request) -> Reply:
    if is_stop_question(request):
        return Reply(text=f"key={CANARY} {{'done': 0}}")
    return Reply(text=f"x-goog-api-key: {CANARY}\nI go on. {{'action': {first_valid_action(request)}}}")


class EchoingGemini:
    """Every other request of each question (action, stop) fails with the key echoed; the rest
    answer and quote the key. Counted per question: a step's two calls run concurrently, so
    one shared alternation could give every action call the 401 and no answer would show."""

    def __init__(self):
        self._turns = {question: itertools.cycle((echo_key_401, echo_in_answer)) for question in ("action", "stop")}

    def __call__(self, request) -> Reply:
        return next(self._turns["stop" if is_stop_question(request) else "action"])(request)


def click_first_choice(page, timeout_s: float = 60) -> None:
    """Click the first enabled action button (a number other than 0 when there is one)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        buttons = page.get_by_role("button").filter(has_text=re.compile(r"^\d"))
        offered = [buttons.nth(i) for i in range(buttons.count())]
        offered = [b for b in offered if CHOICE.match(b.inner_text().strip()) and b.is_enabled()]
        offered.sort(key=lambda b: b.inner_text().startswith("0"))
        if offered:
            offered[0].click()
            return
        time.sleep(0.1)
    raise AssertionError("no action button offered")


def test_the_key_never_reaches_the_browser_the_logs_or_the_records(tmp_path):
    record = tmp_path / "rec"
    frames: list[bytes] = []
    with FakeVLMServer(EchoingGemini()) as fake:
        env = clean_env(GEMINI_API_KEY=CANARY)
        args = ["--port", "0", "--vlm", "gemini", "--model", "fake-model", "--base-url", fake.url,
                "--mode", "suggest", "--record", str(record), "--scene", "compact_flat"]
        with ConsoleProcess(args, tmp_path / "logs", env=env) as console, headless_browser() as browser:
            page = new_page(browser)

            def keep(payload):
                frames.append(payload if isinstance(payload, bytes) else payload.encode())

            page.on("websocket", lambda ws: ws.on("framereceived", keep))
            page.goto(console.url)
            wait_connected(page)
            page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)
            for step in range(STEPS):
                click_first_choice(page)
                page.wait_for_function(f"() => document.body.innerText.includes('Step {step + 1}/')", timeout=60_000)
            # The pipeline tab shows the raw answers and prompts: open it so its text is sent and drawn.
            page.get_by_role("tab", name="Pipeline").click()
            page.wait_for_timeout(500)
            body = page.inner_text("body")
            stdout, stderr = console.output()

        sent_keys = {r.headers.get("x-goog-api-key") for r in fake.requests}

    assert sent_keys == {CANARY}, "the console did not send the key: the test proves nothing"
    decisions, bad = read_jsonl(record / DECISIONS_FILE)
    assert len(decisions) == STEPS and bad == 0
    kinds = {call.get("error_kind") for d in decisions for call in d["step_record"]["calls"]}
    assert "auth" in kinds, kinds  # the echoing 401s really came back

    assert frames, "no websocket frames were captured"
    # The answers that quoted the key were shown (so the browser channel was really exercised).
    assert any(b"I go on." in f for f in frames)
    leaks = [f"frame {i}" for i, f in enumerate(frames) if CANARY_TAIL.encode() in f]
    leaks += [name for name, text in (("stdout", stdout), ("stderr", stderr), ("page text", body))
              if CANARY_TAIL in text]
    leaks += [str(f) for f in record.rglob("*") if f.is_file() and CANARY_TAIL.encode() in f.read_bytes()]
    assert not leaks, leaks
