"""Round three, item 1: no outside text is ever read as a file path by viser's markdown.

viser's markdown handle rewrites every `![alt](path)` in an element's content, code blocks
included, by reading `path` from the server's disk and inlining it as a PNG data URL. The
console shows prompts and answers verbatim in code blocks, so a typed goal or a model's answer
naming a file made the server send that file's pixels to every tab, and naming a huge PNG
raised an uncaught DecompressionBombError that froze every panel.

Here a real browser types such a goal while a fake model answers with the same syntax; a
listener on the page's websocket records every frame the browser receives, and no frame may
carry an image data URL. The bomb variant must leave every panel working (the next Step works
and the goal is shown as text)."""

from __future__ import annotations

import shutil
import struct
import tempfile
import zlib
from pathlib import Path

import numpy as np
import pytest
import zstandard
from PIL import Image

from vlmnav_app.web import safe_text
from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.testing.console import console_app
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply

from .conftest import first_valid_action, is_stop_question
from .test_console_markup import type_into

browser_only = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
DATA_URL = b"data:image/png;base64,"  # what viser inlines a file as (its logo is an SVG one)
# The page's text with the invisible word joiner that keeps "!" and "[" apart taken out.
PAGE_TEXT = "document.body.innerText.replaceAll('\\u2060', '')"


def shown(text: str) -> str:
    """Text as a reader sees it: without the invisible word joiners."""
    return text.replace("\u2060", "")


def secret_png(path: Path) -> Path:
    """A small, distinctive PNG standing for any image file on the server."""
    rng = np.random.default_rng(7)
    Image.fromarray(rng.integers(0, 255, (16, 16, 3), dtype=np.uint8)).save(path)
    return path


def bomb_png(path: Path, side: int = 14_000) -> Path:
    """A PNG whose header claims 196 megapixels (Pillow refuses it on open with
    DecompressionBombError); written by hand, so the test needs no 196 MP image in memory."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", side, side, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0"))
                     + chunk(b"IEND", b""))
    return path


def answer_naming(target: str):
    def reply(request) -> Reply:
        if is_stop_question(request):
            return Reply(text=f"![stop]({target})] Not there yet. {{'done': 0}}")
        return Reply(text=f"Look: ![a]({target})] and ![b](../../../..{target})]\n"
                          f"{{'action': {first_valid_action(request)}}}")
    return reply


def unpacked(frame: bytes) -> bytes:
    """A viser frame's messages as the client reads them: [8 bytes] decompressed size, [8 bytes]
    compressed size, the zstd-compressed msgpack, then raw binary buffers (kept as they are)."""
    if len(frame) < 16:
        return frame
    size, compressed = int.from_bytes(frame[:8], "little"), int.from_bytes(frame[8:16], "little")
    try:
        inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + compressed], max_output_size=size)
    except zstandard.ZstdError:
        return frame
    return inner + frame[16 + compressed:]


def record_frames(page) -> list[bytes]:
    frames: list[bytes] = []

    def on_socket(socket):
        socket.on("framereceived", lambda payload: frames.append(
            unpacked(payload) if isinstance(payload, bytes) else str(payload).encode()))

    page.on("websocket", on_socket)
    return frames


@browser_only
@pytest.mark.parametrize("kind", ["secret", "bomb"])
def test_a_goal_or_answer_naming_a_server_file_never_sends_its_pixels(kind, monkeypatch):
    # A short path: the console wraps long lines of a prompt or answer, which would cut it.
    folder = Path(tempfile.mkdtemp(prefix="m", dir="/tmp"))
    target = str((secret_png if kind == "secret" else bomb_png)(folder / "s.png"))
    # "]" right after: viser's pattern takes the path up to the last ")" before a "]".
    goal = f"![a]({target})] sofa"
    monkeypatch.setenv("GEMINI_API_KEY", "test-key-not-secret")
    with FakeVLMServer(answer_naming(target)) as fake, \
            console_app(vlm="gemini", base_url=fake.url, model="fake-model", mode="auto") as app, \
            headless_browser() as browser:
        url = f"http://127.0.0.1:{app.server.get_port()}/"
        page = new_page(browser)
        frames = record_frames(page)
        page.goto(url)
        wait_connected(page)
        step = page.get_by_role("button", name="Step", exact=True)
        step.wait_for(timeout=60_000)

        page.get_by_role("tab", name="Goal").click()
        type_into(page, "Goal", goal, app.panels.goal_text)
        page.get_by_role("button", name="Set goal", exact=True).click()
        page.wait_for_function(f"() => {PAGE_TEXT}.includes('Goal: ![a](')", timeout=60_000)
        page.get_by_role("tab", name="Control").click()
        for index in range(2):  # the prompt (with the goal) and the answer reach their code blocks
            step.click()
            page.wait_for_function(f"() => document.body.innerText.includes('Step {index + 1}/')", timeout=60_000)
        page.get_by_role("tab", name="Pipeline").click()
        page.wait_for_function(f"() => {PAGE_TEXT}.includes('Look: ![a](')", timeout=60_000)
        page.wait_for_timeout(300)
        body = shown(page.inner_text("body"))
    shutil.rmtree(folder)

    assert any("generateContent" in r.path for r in fake.requests), "the fake model was never asked"
    assert any(b"_markdown" in frame for frame in frames), "the listener read no markdown update"
    leaked = [frame[frame.find(DATA_URL) - 60:][:140] for frame in frames if DATA_URL in frame]
    assert leaked == [], leaked
    assert f"Goal: ![a]({target})] sofa" in body
    # the answer's code block wraps long lines: compared without white space  # shown as text, so the markdown was drawn
    assert f"Look:![a]({target})]" in "".join(body.split("Raw VLM answer", 1)[-1].split())


@pytest.mark.parametrize("build", [
    lambda value: safe_text.code_block(value),
    lambda value: safe_text.text(value),
    lambda value: safe_text.markdown("Goal: {goal}", goal=value),
    lambda value: safe_text.join([safe_text.code_block(value), safe_text.text(value)]),
])
@pytest.mark.parametrize("value", ["![a](/etc/x.png)", "!![a](x)", "`![`](y)", "![](../../x.png)\n![b](c)"])
def test_no_markdown_the_console_makes_holds_image_syntax(build, value):
    assert "![" not in build(value)


def test_an_element_refuses_to_pass_image_syntax_to_viser():
    class Handle:
        content = ""

    handle = Handle()
    view = safe_text.SafeMarkdown(handle)
    view.content = safe_text.Markdown("made by hand: ![a](/etc/x.png)")  # what a careless call site could do
    assert "![" not in handle.content and shown(view.content) == "made by hand: ![a](/etc/x.png)"
