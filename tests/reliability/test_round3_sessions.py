"""Issue 25, round three, items 2-5, 10 and 12: per-client session places, ids and uploads,
against a real viser server with real websocket clients (round3_clients.py) and real page
requests. Each test failed on the code before its fix (docs/RELIABILITY.md, "Round three")."""

from __future__ import annotations

import asyncio
import io
import time
import uuid
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.console.sessions import ConsoleSessions
from vlmnav_app.web.serve_settings import SessionSettings
from vlmnav_app.testing.console import console_app

from tests.conftest import wait_until
from tests.console.conftest import console_settings
from tests.reliability.round3_clients import FULL, STEP, TAKEN, Tab, issued_cookie, page, visit
from tests.reliability.test_console_cookies import handshake

PLANTED = "planted-by-another-app-0123456789"  # 33 characters: what the old check accepted


@pytest.fixture
def make_host():
    """SessionHosts on free ports with a small camera; each counts the sessions it built."""
    hosts = []

    def build(**limits) -> ConsoleSessions:
        settings = replace(console_settings(max_steps=10, width=160, height=90),
                           sessions=SessionSettings(kind="per-client", **limits))
        host = ConsoleSessions(settings)
        host.built = []
        build_session = host._build_session

        def counted(number):
            session = build_session(number)
            host.built.append(session)
            return session

        host._build_session = counted
        hosts.append(host)
        return host

    yield build
    for host in hosts:
        host.close()


def cookie_line(host, value: str) -> str:
    return f"{host.cookie.name}={value}"


# -- item 2: places that nothing could bring back ----------------------------------------------


def test_connections_without_an_issued_cookie_free_their_place_when_they_close(make_host):
    host = make_host(max_sessions=3)
    port = host.server.get_port()
    for cookie in (None, cookie_line(host, PLANTED), cookie_line(host, "self-chosen-0000000000000000")):
        tab = asyncio.run(visit(port, cookie))
        assert tab.has_button(STEP) and not tab.saw(FULL)
    wait_until(lambda: not host.sessions, "the three places to be freed at disconnect", timeout_s=20)
    # The next real browser (its page set the cookie) gets a session; it keeps its place after
    # its tab closes (a reload comes back to it).
    real = issued_cookie(port)
    tab = asyncio.run(visit(port, real))
    assert tab.has_button(STEP) and not tab.saw(FULL)
    time.sleep(0.5)
    assert list(host.sessions) == [real.split("=", 1)[1]]


def test_an_unused_session_is_freed_soon_after_its_tab_closes_a_used_one_is_kept(make_host):
    host = make_host(max_sessions=3, unused_timeout_s=60, idle_timeout_s=600)
    port = host.server.get_port()
    unused, used = issued_cookie(port), issued_cookie(port)
    asyncio.run(visit(port, unused))

    async def press_step():
        tab = await Tab(port, used).open()
        await tab.wait_for(STEP)
        await tab.press(STEP)
        await asyncio.sleep(1.0)
        await tab.close()

    asyncio.run(press_step())
    sessions = {cookie: host.sessions[cookie.split("=", 1)[1]] for cookie in (unused, used)}
    wait_until(lambda: all(cs.client_id is None for cs in sessions.values()), "both tabs to be gone")
    later = max(cs.last_active for cs in sessions.values()) + 61
    assert host.free_idle(now=later) == [sessions[unused].sid]
    assert list(host.sessions) == [sessions[used].sid]


# -- item 3: arriving together ---------------------------------------------------------------


def test_the_cap_holds_when_eight_browsers_arrive_together(make_host):
    host = make_host(max_sessions=2)
    port = host.server.get_port()
    cookies = [issued_cookie(port) for _ in range(8)]

    async def together():
        return await asyncio.gather(*(visit(port, cookie, linger_s=0.5) for cookie in cookies))

    tabs = asyncio.run(together())
    served = [tab for tab in tabs if tab.has_button(STEP)]
    assert len(host.built) == 2, f"{len(host.built)} sessions were built for a cap of 2"
    assert len(served) == 2 and sum(tab.saw(FULL) for tab in tabs) == 6
    assert len(host.sessions) == 2


# -- item 4: one new id, two connections at once -----------------------------------------------


def test_two_connections_with_the_same_new_cookie_build_one_session(make_host):
    host = make_host(max_sessions=4)
    port = host.server.get_port()
    cookie = issued_cookie(port)

    async def both():
        return await asyncio.gather(*(visit(port, cookie, until=(STEP, TAKEN), linger_s=2.0) for _ in range(2)))

    tabs = asyncio.run(both())
    assert len(host.built) == 1, f"{len(host.built)} sessions were built for one id (the others are orphans)"
    assert list(host.sessions) == [cookie.split("=", 1)[1]]
    assert host.sessions[cookie.split("=", 1)[1]].session is host.built[0]
    # One has the console; the other gave it up like a first tab when a second one opens.
    assert sum(tab.saw(TAKEN) for tab in tabs) == 1 and any(tab.has_button(STEP) and not tab.saw(TAKEN) for tab in tabs)


# -- item 5: fixation ------------------------------------------------------------------------------


def test_a_planted_cookie_is_never_a_session_id_and_cannot_take_a_session_over(make_host):
    host = make_host(max_sessions=4)
    port = host.server.get_port()
    planted = cookie_line(host, PLANTED)
    # The page answers a planted value with a fresh cookie of its own (same name and path: the
    # browser replaces the planted one).
    status, headers = page(port, planted)
    assert status == 200 and "Set-Cookie" in headers, headers
    fresh = headers["Set-Cookie"].split(";", 1)[0]
    assert fresh.startswith(f"{host.cookie.name}=") and fresh != planted

    async def victim_then_attacker():
        victim = await Tab(port, planted).open()
        await victim.wait_for(STEP)
        attacker = await Tab(port, planted).open()
        await attacker.wait_for(STEP)
        await asyncio.sleep(1.0)
        still_there = not victim.saw(TAKEN)
        ids = set(host.sessions)
        await attacker.close()
        await victim.close()
        return victim, attacker, still_there, ids

    victim, attacker, still_there, ids = asyncio.run(victim_then_attacker())
    assert still_there, "a second connection with a planted id took the first one's session"
    assert attacker.has_button(STEP) and len(host.built) == 2
    assert PLANTED not in ids and len(ids) == 2


def test_a_server_issued_id_does_take_its_session_over_and_the_first_tab_is_told(make_host):
    host = make_host(max_sessions=4)
    port = host.server.get_port()
    cookie = issued_cookie(port)

    async def two_tabs():
        first = await Tab(port, cookie).open()
        await first.wait_for(STEP)
        second = await visit(port, cookie, linger_s=1.0)
        await first.wait_for(TAKEN, timeout_s=30)
        await first.close()
        return second

    second = asyncio.run(two_tabs())
    assert second.has_button(STEP) and not second.saw(TAKEN) and len(host.built) == 1


# -- item 10: large foreign cookies --------------------------------------------------------------


def foreign_cookies(count: int = 3, size: int = 4000) -> list[str]:
    """What other apps on 127.0.0.1 set: `count` cookies of about `size` bytes."""
    return [f"other_app_{i}=" + "x" * (size - 12) for i in range(count)]


@pytest.fixture(scope="module")
def shared_console():
    with console_app(width=160, height=90) as app:
        yield app


def test_three_4kb_foreign_cookies_still_get_the_page_and_the_websocket(shared_console):
    port = shared_console.server.get_port()
    header = "; ".join(foreign_cookies())
    assert len(header) > 8192
    assert page(port, header)[0] == 200
    assert handshake(port, header) is None  # accepted, and the console's state arrived
    # Sixteen full-size ones (64 KiB) still fit; one line beyond that is refused, not served.
    assert page(port, "; ".join(foreign_cookies(15)))[0] == 200


# -- item 12: stalled uploads ------------------------------------------------------------------------

UPLOAD_LABEL = "Upload goal image (PNG/JPEG, <= 10 MB)"


def png_bytes() -> bytes:
    image = np.zeros((120, 160, 3), np.uint8)
    image[20:80, 30:100] = (240, 240, 240)
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG")
    return buffer.getvalue()


def start_upload(button: str, transfer: str, size: int) -> dict:
    return {"type": "FileTransferStartUpload", "source_component_uuid": button, "transfer_uuid": transfer,
            "filename": "goal.png", "mime_type": "image/png", "part_count": 1, "size_bytes": size}


def test_a_tab_whose_uploads_stall_does_not_block_everyone_elses(shared_console):
    app = shared_console
    app.gui_guard.limits = replace(app.gui_guard.limits, upload_stall_s=0.5)
    port = app.server.get_port()
    content = png_bytes()

    async def stall_then_upload():
        staller = await Tab(port).open()
        await staller.wait_for(UPLOAD_LABEL)
        button = staller.uuid(UPLOAD_LABEL)
        for _ in range(app.gui_guard.limits.max_uploads_in_flight):  # starts, and never a part
            await staller.send(start_upload(button, str(uuid.uuid4()), 50_000))
        await asyncio.sleep(1.0)
        other = await Tab(port).open()
        await other.wait_for(UPLOAD_LABEL)
        transfer = str(uuid.uuid4())
        await other.send(start_upload(button, transfer, len(content)))
        await other.send({"type": "FileTransferPart", "source_component_uuid": button, "transfer_uuid": transfer,
                          "part_index": 0, "content": content})
        deadline = time.monotonic() + 30
        while app.session.goal.kind != "image" and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        refused = other.saw("another upload is still in progress")
        try:
            told = await staller.wait_for("Upload stopped", timeout_s=10) is not None
        except AssertionError:
            told = False
        await other.close()
        await staller.close()
        return refused, told

    refused, told = asyncio.run(stall_then_upload())
    assert not refused and app.session.goal.kind == "image", "a stalled tab held the upload cap"
    assert told, "the stalled tab was not told its uploads were dropped"
