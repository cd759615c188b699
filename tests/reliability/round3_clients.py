"""Real clients of a real console for the round-three session tests (issue 25): a page request
that gets the server's cookie, and a websocket client speaking viser's protocol that records
everything the server sends it (labels, markdown, notifications) as text."""

from __future__ import annotations

import asyncio
import http.client
import time

import msgspec
import viser
import websockets

from vlmnav_app.bench.sessions_perf import _camera_message, decode

STEP = "Step"
FULL = "This console is full"
TAKEN = "This session is open in another tab"


def page(port: int, cookie: str | None = None) -> tuple[int, dict[str, str]]:
    """GET / as a browser does first: the status and the response headers."""
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    try:
        connection.putrequest("GET", "/")
        if cookie is not None:
            connection.putheader("Cookie", cookie.encode("utf-8"))
        connection.endheaders()
        response = connection.getresponse()
        response.read()
        return response.status, dict(response.getheaders())
    finally:
        connection.close()


def issued_cookie(port: int) -> str:
    """The session cookie the page sets (name=value), as a browser would keep it."""
    status, headers = page(port)
    assert status == 200, status
    return headers["Set-Cookie"].split(";", 1)[0]


class Tab:
    """One websocket client: `await tab.open()`, then `await tab.wait_for(text)`."""

    def __init__(self, port: int, cookie: str | None = None):
        self.port, self.cookie = port, cookie
        self.messages: list[dict] = []
        self.socket = None
        self._reader = None
        self._seen = asyncio.Event()

    async def open(self) -> "Tab":
        headers = {"Cookie": self.cookie} if self.cookie else {}
        self.socket = await websockets.connect(f"ws://127.0.0.1:{self.port}",
                                               subprotocols=[f"viser-v{viser.__version__}"],
                                               additional_headers=headers, max_size=None, open_timeout=60)
        self._reader = asyncio.create_task(self._read())
        await self.socket.send(_camera_message())  # viser counts a client as connected from it
        return self

    async def _read(self) -> None:
        try:
            async for payload in self.socket:
                if isinstance(payload, bytes):
                    self.messages.extend(decode(payload))
                    self._seen.set()
        except websockets.ConnectionClosed:
            pass

    def saw(self, text: str) -> bool:
        return any(text in str(m) for m in self.messages)

    def has_button(self, label: str) -> bool:
        return self.uuid(label) is not None

    def uuid(self, label: str) -> str | None:
        return next((m["uuid"] for m in reversed(self.messages)
                     if (m.get("props") or {}).get("label") == label and "uuid" in m), None)

    async def wait_for(self, *texts: str, timeout_s: float = 90) -> str:
        """Until one of `texts` (a button label or any text) has arrived; returns it."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for text in texts:
                if self.has_button(text) or self.saw(text):
                    return text
            self._seen.clear()
            try:
                await asyncio.wait_for(self._seen.wait(), 0.2)
            except asyncio.TimeoutError:
                pass
        raise AssertionError(f"none of {texts} arrived in {timeout_s:.0f} s")

    async def send(self, message: dict) -> None:
        await self.socket.send(msgspec.msgpack.encode(message))

    async def press(self, label: str) -> None:
        await self.send({"type": "GuiUpdateMessage", "uuid": self.uuid(label), "updates": {"value": True}})

    async def close(self) -> None:
        await self.socket.close()
        if self._reader is not None:
            await self._reader


async def visit(port: int, cookie: str | None = None, until=(STEP, FULL), linger_s: float = 0.0) -> Tab:
    """Open a tab, wait until it shows one of `until`, stay `linger_s`, close it."""
    tab = await Tab(port, cookie).open()
    try:
        await tab.wait_for(*until)
        await asyncio.sleep(linger_s)
    finally:
        await tab.close()
    return tab
