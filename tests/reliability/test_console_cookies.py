"""Cookies from other apps on the same host name (cookies are per host, not per port) must not
hide the console's token cookie, and the token cookie is scoped as tightly as HTTP allows.
Real websocket handshakes and HTTP requests against a real console with a token."""

from __future__ import annotations

import asyncio
import http.client

import pytest

from vlmnav_app.testing.console import console_app

TOKEN = "T0ken-for-the-cookie-test"
# What other apps on localhost really set: JSON, spaces, non-ASCII, quotes, no '=' at all.
FOREIGN_COOKIES = {
    "json": 'prefs={"theme":"dark","lang":"en"}',
    "space": "greeting=hello world",
    "non_ascii": "name=café",
    "quoted_comma": 'list="a,b"; x=1,2',
    "no_equals": "flag",
    "brackets": "a[b]=c",
}


def handshake(port: int, *cookies: str) -> int | None:
    """viser's websocket handshake with these Cookie headers: the HTTP status when refused,
    None when accepted (and the console's state arrives)."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidStatus

    import viser

    async def attempt():
        headers = [("Cookie", cookie) for cookie in cookies]
        try:
            async with connect(f"ws://127.0.0.1:{port}/", subprotocols=[f"viser-v{viser.__version__}"],
                               additional_headers=headers, open_timeout=10) as ws:
                await asyncio.wait_for(ws.recv(), 10)
                return None
        except InvalidStatus as refused:
            return refused.response.status_code

    return asyncio.run(attempt())


def page_status(port: int, cookie: str | None = None, path: str = "/") -> tuple[int, dict[str, str]]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    try:
        connection.putrequest("GET", path)
        if cookie is not None:
            connection.putheader("Cookie", cookie.encode("utf-8"))
        connection.endheaders()
        response = connection.getresponse()
        response.read()
        return response.status, dict(response.getheaders())
    finally:
        connection.close()


@pytest.fixture(scope="module")
def token_console():
    with console_app(token=TOKEN) as app:
        yield app.server.get_port()


@pytest.mark.parametrize("case", sorted(FOREIGN_COOKIES))
def test_a_malformed_foreign_cookie_does_not_hide_the_token(token_console, case):
    port = token_console
    mine = f"vlmnav_token_{port}={TOKEN}"
    foreign = FOREIGN_COOKIES[case]
    assert handshake(port, f"{foreign}; {mine}") is None
    assert handshake(port, f"{mine}; {foreign}") is None
    assert handshake(port, foreign, mine) is None  # two Cookie headers
    assert page_status(port, f"{foreign}; {mine}")[0] == 200
    # ... and it lets nobody in who lacks the token.
    assert handshake(port, f"{foreign}; vlmnav_token_{port}=wrong-token-9") == 401
    assert page_status(port, foreign)[0] == 401


def test_another_consoles_cookie_is_not_this_ones(token_console):
    port = token_console
    assert handshake(port, f"vlmnav_token_{port + 1}={TOKEN}") == 401
    assert handshake(port, f"vlmnav_token={TOKEN}") == 401


def test_the_token_cookie_is_named_per_port_http_only_and_same_site_strict(token_console):
    port = token_console
    status, headers = page_status(port, path=f"/?token={TOKEN}")
    assert status == 200
    cookie = headers["Set-Cookie"]
    name_value, *attributes = [part.strip() for part in cookie.split(";")]
    assert name_value == f"vlmnav_token_{port}={TOKEN}"
    assert {"HttpOnly", "SameSite=Strict", "Path=/"} <= set(attributes)
