"""Outside text that reaches viser's markdown (which renders raw HTML) is shown as text.

A fake model answers with a line of four backticks (which closed the old code fence) and then
HTML that runs script: an `<img onerror>` and an `<iframe srcdoc>`. One tab steps the console
with that model; another tab types a model id carrying script and presses New episode, and
types a goal carrying script. A third tab opened afterwards (a late joiner gets every stored
message) and the first two must never run any of it: a loopback listener the payloads would
call must receive nothing, and the JS global the payloads set must stay unset. The payloads'
text must be on the page as text (so the test proves the markdown was really drawn)."""

from __future__ import annotations

import ast
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from vlmnav_app.web import safe_text
from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.testing.console import console_app
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply

from tests.conftest import REPO

from .conftest import first_valid_action, is_stop_question

browser_only = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")


class Listener:
    """A loopback HTTP server that records every request: a payload that ran calls it."""

    def __init__(self):
        self.hits: list[str] = []
        hits = self.hits

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self):  # noqa: N802 (http.server's name)
                hits.append(self.path)
                self.send_response(204)
                self.end_headers()

            do_POST = do_GET  # noqa: N815

            def log_message(self, *args):
                pass

        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self._httpd.server_address[1]}"

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._httpd.shutdown()
        self._httpd.server_close()


def payloads(listener: str, tag: str) -> str:
    """HTML that, if rendered, sets window.__pwned and calls the listener."""
    beacon = f"new Image().src='{listener}/{tag}?t='+encodeURIComponent(location.href)"
    return (f'<img src="x" onerror="window.__pwned=\'{tag}\';{beacon}">'
            f'<iframe srcdoc="<script>parent.__pwned=\'{tag}-frame\';fetch(\'{listener}/{tag}-frame\')</script>">'
            f'</iframe><script>window.__pwned="{tag}-script"</script>')


def fence_breaking_answer(listener: str):
    def reply(request) -> Reply:
        if is_stop_question(request):
            return Reply(text="Not there yet. {'done': 0}")
        html = payloads(listener, "answer")
        return Reply(text=f"I go on.\n````\n{html}\n````\n```\n{html}\n{{'action': {first_valid_action(request)}}}")
    return reply


def pwned(page):
    return page.evaluate("() => window.__pwned || null")


@browser_only
def test_script_in_answers_model_ids_and_goals_never_runs_in_any_tab(monkeypatch):
    monkeypatch.setenv("GEMINI_API_KEY", "test-key-not-secret")
    with Listener() as listener, FakeVLMServer(fence_breaking_answer(listener.url)) as fake, \
            console_app(vlm="gemini", base_url=fake.url, model="fake-model", mode="auto") as app, \
            headless_browser() as browser:
        url = f"http://127.0.0.1:{app.server.get_port()}/"
        stepper, attacker = new_page(browser), new_page(browser)
        for page in (stepper, attacker):
            page.goto(url)
            wait_connected(page)
            page.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)

        # The stepping tab asks the fake model; its answers carry the fence-breaking payload.
        for step in range(2):
            stepper.get_by_role("button", name="Step", exact=True).click()
            stepper.wait_for_function(f"() => document.body.innerText.includes('Step {step + 1}/')", timeout=60_000)
        late = new_page(browser)  # a tab opened afterwards gets every stored message
        late.goto(url)
        wait_connected(late)
        pages = (stepper, attacker, late)
        for page in pages:
            page.get_by_role("tab", name="Pipeline").click()
        answers = [_text_after(page, "Raw VLM answer", "srcdoc") for page in pages]
        marks_after_answers = [pwned(page) for page in pages]

        # The attacker's tab types a model id and then a goal carrying script, through the page.
        attacker.get_by_role("tab", name="Episode").click()
        type_into(attacker, "Model id", payloads(listener.url, "model"), app.panels.model)
        attacker.get_by_role("button", name="New episode", exact=True).click()
        attacker.wait_for_function("() => !document.body.innerText.includes('gemini (fake-model)')", timeout=60_000)
        attacker.get_by_role("tab", name="Goal").click()
        type_into(attacker, "Goal", "a chair " + payloads(listener.url, "goal"), app.panels.goal_text)
        attacker.get_by_role("button", name="Set goal", exact=True).click()
        for page in pages:
            page.wait_for_function("() => document.body.innerText.includes('Goal: a chair')", timeout=60_000)
            page.wait_for_timeout(500)  # time for an onerror / iframe script to fire
        bodies = [page.inner_text("body") for page in pages]
        marks = [pwned(page) for page in pages]

    assert any(r.body and "generateContent" in r.path for r in fake.requests), "the fake model was never asked"
    assert marks_after_answers == [None, None, None], marks_after_answers
    assert marks == [None, None, None], marks
    assert listener.hits == [], listener.hits
    for answer, body in zip(answers, bodies):  # shown as text: the answer, the model id, the goal
        assert "````" in answer and '<img src="x" onerror=' in answer, answer
        assert 'Backend: gemini (<img src="x" onerror=' in body, body[:3000]
        assert 'Goal: a chair <img src="x" onerror=' in body, body[:3000]


def type_into(page, label: str, text: str, handle) -> None:
    """Fill a viser text input (not linked to its <label>) and wait until the server has it."""
    page.locator(f"xpath=//label[normalize-space(text())='{label}']"
                 "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input").fill(text)
    deadline = time.monotonic() + 30
    while handle.value != text and time.monotonic() < deadline:
        time.sleep(0.05)
    assert handle.value == text


def _text_after(page, heading: str, needle: str, timeout_ms: float = 30_000) -> str:
    """The page's text once `needle` shows (or whatever it shows after the timeout)."""
    try:
        page.wait_for_function(f"() => document.body.innerText.includes({needle!r})", timeout=timeout_ms)
    except Exception:
        pass
    page.wait_for_timeout(500)  # time for an onerror / iframe script to fire
    body = page.inner_text("body")
    return body[body.find(heading):]


# -- the module every markdown goes through ------------------------------------------------------


def test_markdown_content_refuses_plain_strings():
    class Handle:
        content = ""

    view = safe_text.SafeMarkdown(Handle())
    with pytest.raises(TypeError, match="safe_text"):
        view.content = "<img src=x onerror=alert(1)>"
    view.content = safe_text.text("<img src=x onerror=alert(1)>")
    assert "<" not in view.content


@pytest.mark.parametrize("runs", [0, 1, 3, 4, 7])
def test_a_code_fence_is_longer_than_any_backtick_run_inside(runs):
    body = f"a\n{'`' * runs}\n<b>x</b>"
    block = safe_text.code_block(body)
    fence = block.split("\n", 1)[0]
    assert set(fence) == {"`"} and len(fence) > runs and len(fence) >= 3
    assert block == f"{fence}\n{body}\n{fence}"


def test_inline_text_can_neither_open_a_tag_nor_make_markup():
    shown = safe_text.text("<script>x</script> [link](javascript:x) ![i](http://h/) **b** `c`\n# h")
    assert "<" not in shown and ">" not in shown and "\n" not in shown
    for mark in "[]()!*`#":
        assert all(shown[i - 1] == "\\" for i, ch in enumerate(shown) if ch == mark), (mark, shown)


@pytest.mark.parametrize("line", ["- item", "+ item", "12. item", "3) item", "===", "  ---"])
def test_inline_text_cannot_start_a_block(line):
    assert safe_text.markdown("{value}", value=line).lstrip()[0] in "\\0123456789"
    assert "\\" in safe_text.text(line)


def test_no_file_but_safe_text_calls_viser_add_markdown():
    """Every markdown element goes through safe_text.add_markdown (whose content refuses
    plain str), so no call site can put outside text in unescaped."""
    offenders = []
    for path in (REPO / "vlmnav_app").rglob("*.py"):
        if path.name == "safe_text.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr in ("add_markdown", "add_html") and not _is_safe_text(node.func.value):
                offenders.append(f"{path.relative_to(REPO)}:{node.lineno}")
    assert offenders == []


def _is_safe_text(node) -> bool:
    return isinstance(node, ast.Name) and node.id == "safe_text"
