"""The cookie that brings a browser back to its own per-client session after a reload.

viser makes a new client (new id, new handles) for every websocket connection, a reload
included, so the session is found again by an id the page's HTTP response sets as an HttpOnly,
SameSite=Strict cookie; the websocket handshake that follows carries it. Cookies are per host
name, not per port (a port-specific name keeps two consoles apart), and other apps on the same
host set malformed cookies: the value is read with `access.cookie_values` (lenient), never
`http.cookies.SimpleCookie`, which drops the whole header when one cookie is malformed.

Only ids this server issued count (issue 25, items 2 and 5): an id is a random part and an HMAC
of it under a secret made when the process starts, so a value another app planted or a client
chose itself is never taken as a session id (the page answers it with a fresh cookie, and a
websocket that carries it gets a session that ends with its connection). The secret is not
kept anywhere: after a restart every old cookie is simply unknown, as the sessions are gone.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import re
import secrets

from .access import cookie_values

RANDOM_BYTES = 18  # 24 characters of base64url
SIGNATURE_BYTES = 16  # 22 characters: 128 bits an outsider cannot guess
SESSION_ID_PATTERN = re.compile(r"([A-Za-z0-9_-]{24})\.([A-Za-z0-9_-]{22})")
PAGE_PATHS = ("/", "/index.html")


def _b64(data: bytes) -> str:
    return base64.urlsafe_b64encode(data).decode().rstrip("=")


class SessionCookie:
    """A HandshakeGuard (access.install_guards) that never refuses: it only sets the cookie."""

    def __init__(self, port: int, secret: bytes | None = None):
        self.name = f"vlmnav_session_{port}"
        self._secret = secret if secret is not None else secrets.token_bytes(32)

    def refusal(self, request):
        return None

    def response_headers(self, request) -> dict[str, str]:
        page = request.path.split("?", 1)[0] in PAGE_PATHS
        if not page or self.session_id(request.headers.get_all("Cookie")) is not None:
            return {}
        # Same name, path and host as a planted cookie: the browser replaces it with this one.
        return {"Set-Cookie": f"{self.name}={self.issue()}; Path=/; HttpOnly; SameSite=Strict"}

    def issue(self) -> str:
        """A fresh session id (what a page response sets)."""
        random_part = _b64(secrets.token_bytes(RANDOM_BYTES))
        return f"{random_part}.{self._signature(random_part)}"

    def _signature(self, random_part: str) -> str:
        digest = hmac.new(self._secret, f"{self.name}:{random_part}".encode(), hashlib.sha256).digest()
        return _b64(digest[:SIGNATURE_BYTES])

    def is_issued(self, value: str) -> bool:
        found = SESSION_ID_PATTERN.fullmatch(value)
        return found is not None and hmac.compare_digest(found.group(2), self._signature(found.group(1)))

    def session_id(self, cookie_headers) -> str | None:
        """The session id a request carries: None when it carries none that this server issued."""
        for value in cookie_values(cookie_headers, self.name):
            if self.is_issued(value):
                return value
        return None
