"""Issue 25, item 6: memory after per-client sessions end. Sessions opened by real websocket
clients (their cookie from a real page request) and freed must leave nothing behind: no live
session, ConsoleApp, EpisodeSession or viser client; no images in the class's quiz books; and
the server's resident memory back near where it started (it stayed ~20 MB per session higher
before: free memory kept in glibc's per-thread arenas, memory_trim.py)."""

from __future__ import annotations

import asyncio
import gc
import time
from dataclasses import replace
from pathlib import Path

import pytest
import viser

from vlmnav_app.console.app import ConsoleApp
from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.console.sessions import ConsoleSessions
from vlmnav_app.web.sessions import ClientSession
from vlmnav_app.web.serve_settings import SessionSettings

from tests.conftest import wait_until
from tests.console.conftest import console_settings
from tests.reliability.round3_clients import STEP, Tab, issued_cookie

WARM_UP = 2  # the first sessions pay for imports, the scene's shared caches, viser's threads
SOAK = 12  # sessions opened and freed after the warm-up, BATCH at a time
BATCH = 4
# Resident memory the soak may add: measured +33 to +56 MB after the fix, +233 MB after the
# first four sessions and +376 MB after twelve before it (dev-2core host, loaded).
RSS_SLACK_MB = 120


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS in /proc/self/status")


KINDS = (ClientSession, ConsoleApp, EpisodeSession, viser.ClientHandle)


def alive() -> dict[str, set[int]]:
    """The ids of every live object of KINDS, by kind name."""
    gc.collect()
    found: dict[str, set[int]] = {kind.__name__: set() for kind in KINDS}
    for obj in gc.get_objects():
        if type(obj) in KINDS:
            found[type(obj).__name__].add(id(obj))
    return found


@pytest.fixture
def host():
    settings = replace(console_settings(max_steps=10, width=160, height=90),
                       sessions=SessionSettings(kind="per-client", max_sessions=BATCH + 2))
    host = ConsoleSessions(settings)
    yield host
    host.close()


def open_and_free(host, count: int) -> None:
    """`count` sessions, BATCH at a time: a page request, a tab that steps once and a quiz-free
    close, then the idle reaper's work done at once."""
    port = host.server.get_port()

    async def one(cookie: str) -> None:
        tab = await Tab(port, cookie).open()
        await tab.wait_for(STEP)
        await tab.press(STEP)
        await asyncio.sleep(0.3)
        await tab.close()

    async def batch(cookies):
        await asyncio.gather(*(one(cookie) for cookie in cookies))

    for start in range(0, count, BATCH):
        cookies = [issued_cookie(port) for _ in range(min(BATCH, count - start))]
        asyncio.run(batch(cookies))
        wait_until(lambda: all(cs.client_id is None and not (cs.app and cs.app.worker.busy)
                               for cs in list(host.sessions.values())), "the tabs to be gone", timeout_s=60)
        wait_until(lambda: not host.free_idle(now=float("inf")) and not host.sessions, "the sessions to be freed")


def test_sessions_opened_and_freed_leave_nothing_behind(host):
    open_and_free(host, WARM_UP)
    # Objects alive before the soak (another test file's, in the same worker process) are not
    # this soak's: only what the soak made and left alive counts.
    before = alive()
    start = rss_mb()
    open_and_free(host, SOAK)
    assert not host.sessions
    # A freed session's last references go with threads that end a moment later (the lab's
    # quiet-time refresh timer, viser's send loop): measured gone within 1 s. Ten seconds is a leak.
    left = {}

    def nothing_left() -> bool:
        left.update({name: len(ids - before[name]) for name, ids in alive().items()})
        return not any(left.values())

    deadline = time.monotonic() + 10.0
    while not nothing_left() and time.monotonic() < deadline:
        time.sleep(0.25)
    assert left == {"ClientSession": 0, "ConsoleApp": 0, "EpisodeSession": 0, "ClientHandle": 0}, left
    books = host.quiz_class._books
    assert all(r.proposal is None and r.image.size == 0 for book in books.values() for r in book.rounds)
    grown = rss_mb() - start
    assert grown < RSS_SLACK_MB, f"{SOAK} sessions opened and freed left {grown:.0f} MB more resident memory"
