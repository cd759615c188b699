"""Web pages on other sites must not drive a console on the user's machine.

Browsers let any page open a websocket to any address, 127.0.0.1 included, and websockets are
not covered by CORS: without a check, a page the user visits while a console runs could connect
to ws://127.0.0.1:8080, receive the scene and the recording state, and press every button
(cross-site websocket hijacking). A browser always names the page's origin in the handshake, so
a websocket whose `Origin` is not the address it connects to is refused.

A page could also point its own host name at 127.0.0.1 (DNS rebinding) and then be same-origin
with the console; so a console bound to loopback answers only to loopback names in `Host`
(localhost, 127.0.0.1, ::1). A console bound to another address has an access token
(access.py), which such a page cannot know; it accepts any `Host` (the machine's names are not
known here) but still checks the websocket's origin.

Clients that are not browsers (scripts, tests) send no `Origin` and are let through: they run
on the machine already.
"""

from __future__ import annotations

import ipaddress
import re
from http import HTTPStatus
from urllib.parse import urlsplit

from vlmnav_app.errors import UserError

from .access import Refusal, is_loopback

LOOPBACK_NAMES = frozenset({"localhost", "127.0.0.1", "::1"})
CLOSE_CODE = 4403  # websocket close code for a refused origin (4000-4999: application codes)
DEFAULT_PORTS = {"http": 80, "https": 443}
HOST_NAME = re.compile(r"[a-z0-9._-]+")


def host_name(netloc: str | None) -> str | None:
    """"127.0.0.1:8080" -> "127.0.0.1", "[::1]:8080" -> "::1", "LocalHost" -> "localhost"."""
    if not netloc:
        return None
    try:
        return urlsplit(f"//{netloc.strip()}").hostname
    except ValueError:  # a malformed port or bracket
        return None


def allowed_host_name(name: str) -> str:
    """An `--allow-host` value as the guard compares it (lower case, no port); UserError for
    anything that is not a host name or an IP address."""
    parsed = host_name(name) if "/" not in name else None
    if parsed is not None and not HOST_NAME.fullmatch(parsed):
        try:
            ipaddress.ip_address(parsed)
        except ValueError:
            parsed = None
    if not parsed:
        raise UserError(f"--allow-host {name!r} is not a host name (for example: lab-pc.local)")
    return parsed


class SameOriginGuard:
    """`bind_host`: the address the console listens on; loopback restricts `Host` to the
    loopback names and `extra_hosts` (`--allow-host`, for a proxy that keeps its own name)."""

    def __init__(self, bind_host: str, extra_hosts: tuple[str, ...] = ()):
        names = LOOPBACK_NAMES | {bind_host.lower()} | {name.lower() for name in extra_hosts}
        self.allowed_hosts = frozenset(names) if is_loopback(bind_host) else None

    def refusal(self, request) -> Refusal | None:
        host = request.headers.get("Host")
        if self.allowed_hosts is not None and host_name(host) not in self.allowed_hosts:
            return Refusal(HTTPStatus.FORBIDDEN, f"this console answers only to {_names(self.allowed_hosts)}: "
                           "open the address it printed at start-up, or start it with --allow-host "
                           f"{(host_name(host) or 'NAME')[:100]}\n", CLOSE_CODE)
        origin = request.headers.get("Origin")
        upgrade = (request.headers.get("Upgrade") or "").lower() == "websocket"
        if upgrade and origin is not None and not _same_address(origin, host, self.allowed_hosts or frozenset()):
            return Refusal(HTTPStatus.FORBIDDEN, "websocket from another site refused: open the console's "
                           "own address\n", CLOSE_CODE)
        return None

    def response_headers(self, request) -> dict[str, str]:
        return {}


def _same_address(origin: str, host: str | None, aliases: frozenset[str]) -> bool:
    """Does the page's origin (scheme://host[:port]) name the address the socket reached?
    Names in `aliases` (the loopback names) count as one: a page opened at localhost may
    connect to 127.0.0.1 on the same port."""
    if host is None:
        return False
    try:
        parts = urlsplit(origin.strip())
        origin_port = parts.port or DEFAULT_PORTS.get(parts.scheme)
        target = urlsplit(f"//{host.strip()}")
        target_port = target.port or DEFAULT_PORTS.get(parts.scheme)  # the page's scheme reached it
    except ValueError:
        return False
    same_name = parts.hostname == target.hostname or {parts.hostname, target.hostname} <= aliases
    return parts.scheme in ("http", "https") and parts.hostname is not None and same_name \
        and origin_port == target_port


def _names(hosts: frozenset[str] | set[str]) -> str:
    return ", ".join(sorted(hosts))
