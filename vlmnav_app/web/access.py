"""An access token for a console that other machines can reach.

viser has no authentication: every websocket client receives the whole scene and GUI state
(and may press every button). Bound to loopback that is the local user only; bound to any
other address (`--host 0.0.0.0`) the console refuses to start without a token, and then every
HTTP request and every websocket handshake must present it:

- the page is opened as `http://HOST:PORT/?token=TOKEN`; that response sets an HttpOnly,
  SameSite=Strict cookie holding the token (viser's page connects its websocket to the same
  address without the query string, so the cookie is what the handshake carries);
- a request without the token (or its cookie) gets `401 access token required` and nothing
  else: the page itself is not served and a websocket handshake is refused before viser sees
  the connection, so no scene or GUI message is ever sent to it.

viser 1.1.1 offers no hook for the HTTP handshake, so the guard wraps the `process_request` of
the websockets server viser started (found by its listening port); a connect callback at
viser's connection layer closes any connection without the token as a second line (and covers
the moment between the server starting and the guard being installed). If either piece cannot
be found (another viser version), the console refuses to start rather than run unguarded.

Every console, token or not, also runs `origin.SameOriginGuard` through the same hook: a web
page on another site must not drive a console on the user's own machine.

Header lines: websockets reads each request header line with a limit of 8,192 bytes and drops a
request over it with no answer at all. Other apps on the same host name (cookies are per host,
not per port) easily make the Cookie line longer: three 4 KB cookies locked every user out of
the page and the websocket (issue 25, item 10). viser 1.1.1 passes no such setting, and
websockets 16 has it only as the module global `websockets.http11.MAX_LINE_LENGTH` (read at each
request), so `install_guards` raises it to `MAX_HEADER_LINE` for the process. Beyond that the
request is still dropped unanswered (docs/upstream/websockets-431.patch: answer 431 instead).
"""

from __future__ import annotations

import asyncio
import hmac
import inspect
import ipaddress
import re
from http import HTTPStatus
from typing import Mapping, NamedTuple, Protocol, Sequence
from urllib.parse import parse_qs, urlsplit

from websockets import http11

from vlmnav_app.errors import UserError

TOKEN_ENV = "VLMNAV_TOKEN"
TOKEN_PARAM = "token"
MIN_TOKEN_LENGTH = 8
# Characters that need no escaping in a URL query or a cookie value.
TOKEN_PATTERN = re.compile(r"[A-Za-z0-9._~-]+")
DENIED_TEXT = ("access token required: open the address the console printed at start-up "
               "(it ends in ?token=...)\n")
CLOSE_CODE = 4401  # websocket close code for "no token" (4000-4999: application codes)
# A header line (the Cookie line, above all) may be this long: a browser keeps up to 180 cookies
# of 4 KB per host, so no limit fits every case; 64 KiB holds sixteen full-size foreign cookies
# and bounds what one handshake may make the server buffer (128 lines, 8 MiB).
MAX_HEADER_LINE = 64 * 1024


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name other than localhost: it may resolve to anything


def resolve_token(host: str, token: str | None, environ: Mapping[str, str]) -> str | None:
    """The token to enforce: --token, else $VLMNAV_TOKEN, else None. A non-loopback host
    without one is refused (UserError); a token must be URL-safe and long enough."""
    token = token if token is not None else environ.get(TOKEN_ENV)
    token = token.strip() if token is not None else None
    if not token:
        if is_loopback(host):
            return None
        raise UserError(
            f"--host {host} makes the console reachable from other machines and it has no login: "
            f"pass --token TOKEN or set {TOKEN_ENV} (for example: python -c "
            "\"import secrets; print(secrets.token_urlsafe(16))\")"
        )
    if len(token) < MIN_TOKEN_LENGTH or not TOKEN_PATTERN.fullmatch(token):
        raise UserError(f"the access token must be at least {MIN_TOKEN_LENGTH} characters of "
                        "A-Z a-z 0-9 . _ ~ - (it goes into a URL and a cookie)")
    return token


class Refusal(NamedTuple):
    """How a guard turns a request away: an HTTP answer to the handshake, or a websocket close
    code for a connection that got past it."""

    status: HTTPStatus
    text: str
    close_code: int


class HandshakeGuard(Protocol):
    def refusal(self, request) -> Refusal | None:
        """`request`: a websockets Request (path with query, headers). None: let it through."""

    def response_headers(self, request) -> dict[str, str]:
        """Headers to add to an accepted request's response."""


class TokenGuard:
    """Checks every HTTP request and websocket handshake of one viser server for the token."""

    def __init__(self, token: str, port: int):
        self._token = token.encode()
        # Cookies are per host, not per port: a port-specific name keeps two consoles apart.
        self.cookie_name = f"vlmnav_token_{port}"

    def _matches(self, candidate: str | None) -> bool:
        return candidate is not None and hmac.compare_digest(candidate.encode(), self._token)

    def token_in_query(self, path: str) -> bool:
        values = parse_qs(urlsplit(path).query).get(TOKEN_PARAM, [])
        return any(self._matches(value) for value in values)

    def token_in_cookie(self, *cookie_headers: str | None) -> bool:
        return any(self._matches(value) for value in cookie_values(cookie_headers, self.cookie_name))

    def allows(self, request) -> bool:
        """`request`: a websockets Request (path with query, headers)."""
        return self.token_in_query(request.path) or self.token_in_cookie(*request.headers.get_all("Cookie"))

    def refusal(self, request) -> Refusal | None:
        return None if self.allows(request) else Refusal(HTTPStatus.UNAUTHORIZED, DENIED_TEXT, CLOSE_CODE)

    def response_headers(self, request) -> dict[str, str]:
        return {"Set-Cookie": self.cookie()} if self.token_in_query(request.path) else {}

    def cookie(self) -> str:
        return f"{self.cookie_name}={self._token.decode()}; Path=/; HttpOnly; SameSite=Strict"


def cookie_values(cookie_headers, name: str) -> list[str]:
    """Every value of cookie `name` in the Cookie headers, read leniently.

    Not http.cookies.SimpleCookie: it drops the whole header when any one cookie in it is
    malformed, and other apps on the same host name (cookies are per host, not per port) set
    JSON values, spaces and non-ASCII characters; one of them must not hide the token."""
    values = []
    for header in cookie_headers:
        for pair in (header or "").split(";"):
            key, equals, value = pair.partition("=")
            if equals and key.strip() == name:
                value = value.strip()
                values.append(value[1:-1] if len(value) >= 2 and value[0] == value[-1] == '"' else value)
    return values


def install_guards(viser_server, guards: Sequence[HandshakeGuard]) -> None:
    """Run `guards`, in order, on every HTTP request and websocket handshake of a running
    viser server, and close any connection that got in before they were installed."""
    from . import viser_internals as vi  # here: importing access.py alone imports no viser, as before

    vi.make_message_events_thread_safe()  # every front end's server: viser's push races otherwise
    vi.make_message_text_utf8_safe()  # and one lone surrogate in a message closed every tab
    websock = vi.websock_server(viser_server)
    live = vi.live_connections(viser_server, default=None)
    if live is None or not hasattr(websock, "on_client_connect"):
        raise RuntimeError("cannot guard the console's connections with this viser version")
    allow_long_header_lines()
    ws_server = vi.websockets_server_on_port(viser_server.get_port())
    original = ws_server.process_request

    def first_refusal(request) -> Refusal | None:
        return next((r for r in (guard.refusal(request) for guard in guards) if r is not None), None)

    async def process_request(connection, request):
        refusal = first_refusal(request)
        if refusal is not None:
            return connection.respond(refusal.status, refusal.text)
        response = original(connection, request) if original is not None else None
        if inspect.isawaitable(response):
            response = await response
        if response is not None:
            for guard in guards:
                for name, value in guard.response_headers(request).items():
                    response.headers[name] = value
        return response

    ws_server.process_request = process_request

    async def on_connect(client_connection) -> None:
        connection = live.get(client_connection.client_id)
        refusal = first_refusal(connection.request) if connection is not None else None
        if refusal is not None:
            await connection.close(refusal.close_code, _reason(refusal))

    websock.on_client_connect(on_connect)
    # Anyone who connected before the guards were in place is checked now.
    loop = vi.event_loop(viser_server)
    for connection in tuple(live.values()):
        refusal = first_refusal(connection.request)
        if refusal is not None:
            asyncio.run_coroutine_threadsafe(connection.close(refusal.close_code, _reason(refusal)), loop)


def allow_long_header_lines(limit: int = MAX_HEADER_LINE) -> None:
    """Let websockets read header lines up to `limit` bytes (never lowers a larger setting,
    e.g. one from $WEBSOCKETS_MAX_LINE_LENGTH)."""
    if not isinstance(getattr(http11, "MAX_LINE_LENGTH", None), int):
        raise RuntimeError("cannot raise the header line limit with this websockets version")
    http11.MAX_LINE_LENGTH = max(http11.MAX_LINE_LENGTH, limit)


def _reason(refusal: Refusal) -> str:
    return refusal.text.strip()[:120]  # a close reason has at most 123 bytes
