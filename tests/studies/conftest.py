"""A study console on a free port (the oracle, real simulator), participants in headless Chromium,
and the websocket frames a page received, decoded as viser sends them."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from vlmnav_app.testing.browser import new_page, wait_connected

from tests.conftest import wait_until
from tests.console.conftest import console_settings
from tests.console.test_browser import text_input


@pytest.fixture
def make_study(tmp_path):
    from vlmnav_app.studies.host import StudyHost
    from vlmnav_app.studies.protocol import parse_protocol

    hosts = []

    def build(protocol: dict, **overrides):
        """`overrides`: console settings (port=P to start again where a closed host was)."""
        settings = replace(console_settings(**overrides), record_dir=tmp_path / "records")
        host = StudyHost(settings, parse_protocol(protocol))
        hosts.append(host)
        return host

    yield build
    for host in hosts:
        host.close()


def decode_frame(payload: bytes) -> tuple[list[dict], bytes]:
    """viser's wire format: [8 B inner size][8 B compressed size][zstd msgpack][binary buffers].
    Returns the messages and every binary piece (the buffers and bytes inside the messages)."""
    import msgspec
    import zstandard

    inner_size = int.from_bytes(payload[:8], "little")
    compressed_size = int.from_bytes(payload[8:16], "little")
    inner = zstandard.ZstdDecompressor().decompress(payload[16:16 + compressed_size], max_output_size=inner_size)
    messages = msgspec.msgpack.decode(inner)["messages"]
    return messages, b"".join([payload[16 + compressed_size:], *_bytes_in(messages)])


def _bytes_in(value) -> list[bytes]:
    if isinstance(value, (bytes, bytearray)):
        return [bytes(value)]
    if isinstance(value, dict):
        return [b for v in value.values() for b in _bytes_in(v)]
    if isinstance(value, (list, tuple)):
        return [b for v in value for b in _bytes_in(v)]
    return []


def record_frames(page) -> list:
    """Every websocket frame the page receives from now on, decoded: (messages as JSON text, binary)."""
    frames: list = []

    def on_socket(socket):
        socket.on("framereceived", lambda payload: frames.append(
            (lambda decoded: (json.dumps(decoded[0], default=lambda v: '<bytes>'), decoded[1]))(decode_frame(payload))
            if isinstance(payload, bytes) else (payload, b"")))

    page.on("websocket", on_socket)
    return frames


def enter_code_and_start(page, participant, code: str) -> None:
    field = text_input(page, "Participant code")
    field.fill(code)
    field.press("Enter")
    wait_until(lambda: participant.widgets["code"].value == code, "the code to reach the server")
    page.get_by_role("button", name="Start the study").click()
    wait_until(lambda: participant.item is not None, "the first episode")


def study_url(host) -> str:
    return f"http://127.0.0.1:{host.server.get_port()}"


def start_recorded_participant(browser, host, code: str):
    """A fresh page whose every websocket frame is recorded from before it loads, through the
    welcome page to the study's first episode under `code`: (page, frames, participant)."""
    page = new_page(browser)
    frames = record_frames(page)
    page.goto(study_url(host))
    wait_connected(page)
    page.get_by_role("button", name="Start the study").wait_for(timeout=60_000)
    participant = host.participants()[0]
    enter_code_and_start(page, participant, code)
    return page, frames, participant
