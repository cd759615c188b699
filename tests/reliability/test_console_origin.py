"""Pages on other sites cannot drive a console: a websocket from another origin, or any request
naming a host other than loopback (DNS rebinding), is refused; the console's own page, and
scripts that send no Origin, get in. A real console (viser server) on a free port."""

from __future__ import annotations

import asyncio
import http.client
import http.server
import threading
from types import SimpleNamespace

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.web.origin import SameOriginGuard, host_name
from vlmnav_app.web.serve_settings import console_settings

from tests.conftest import run_cli

from .conftest import assert_one_line_error, clean_env

browser_only = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")


@pytest.fixture(scope="module")
def console():
    from vlmnav_app.console.app import ConsoleApp
    from vlmnav_app.web.server_pieces import quiet_server

    app = ConsoleApp(console_settings(port=0, vlm="oracle"), server=quiet_server("127.0.0.1", 0))
    yield app
    app.close()


def handshake(port: int, origin: str | None = None) -> int | None:
    """viser's websocket as a browser opens it from `origin`: the HTTP status if refused, None
    if accepted (an accepted client receives the state at once)."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidStatus

    import viser

    async def attempt():
        try:
            async with connect(f"ws://127.0.0.1:{port}", origin=origin, open_timeout=10,
                               subprotocols=[f"viser-v{viser.__version__}"]) as ws:
                await asyncio.wait_for(ws.recv(), 10)
                return None
        except InvalidStatus as refused:
            return refused.response.status_code

    return asyncio.run(attempt())


def get(port: int, host: str, upgrade: bool = False) -> tuple[int, str]:
    """A raw HTTP request to the console that names `host` in its Host header."""
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    headers = {"Host": host}
    if upgrade:
        headers.update({"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
                        "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="})
    try:
        connection.request("GET", "/", headers=headers)
        response = connection.getresponse()
        return response.status, response.read(2000).decode("utf-8", "replace")
    finally:
        connection.close()


def test_the_consoles_own_origin_and_scripts_get_in(console):
    port = console.server.get_port()
    assert handshake(port, origin=f"http://127.0.0.1:{port}") is None
    assert handshake(port, origin=f"http://localhost:{port}") is None  # a name for the same address
    assert handshake(port) is None  # no Origin: not a browser


@pytest.mark.parametrize("origin", ["http://evil.example", "http://127.0.0.1:1", "http://127.0.0.1.evil.example:{port}",
                                    "null", "file://", "not a url"])
def test_a_websocket_from_another_origin_is_refused(console, origin):
    port = console.server.get_port()
    assert handshake(port, origin=origin.format(port=port)) == 403


@pytest.mark.parametrize("upgrade", [False, True])
def test_a_rebound_host_name_is_refused(console, upgrade):
    port = console.server.get_port()
    status, body = get(port, f"evil.example:{port}", upgrade=upgrade)
    assert status == 403
    assert "answers only to" in body and "<html" not in body.lower()
    status, body = get(port, f"127.0.0.1:{port}")
    assert status == 200 and "<html" in body.lower()  # the page itself still loads


def test_host_names():
    assert host_name("127.0.0.1:8080") == "127.0.0.1"
    assert host_name("[::1]:8080") == "::1"
    assert host_name("LocalHost") == "localhost"
    assert host_name(None) is None and host_name("[::1") is None


def test_a_console_with_a_token_accepts_any_host_name_but_not_other_origins():
    guard = SameOriginGuard("0.0.0.0")
    request = lambda **headers: SimpleNamespace(headers=headers)  # noqa: E731
    assert guard.refusal(request(Host="lab-pc.local:8080")) is None
    assert guard.refusal(request(Host="lab-pc.local:8080", Origin="http://lab-pc.local:8080", Upgrade="websocket")) is None
    assert guard.refusal(request(Host="lab-pc.local:8080", Origin="http://evil.example", Upgrade="websocket")).status == 403


@browser_only
def test_a_page_on_another_site_cannot_open_the_consoles_websocket(console):
    """The attack itself, in Chromium: a page served from another origin opens a websocket to
    the console, as any site the user visits could. It gets no message; the console's own page
    in the same browser works."""
    import viser

    port = console.server.get_port()
    page_html = f"""<!doctype html><html><body><script>
      window.result = {{messages: 0, closed: false, opened: false}};
      const ws = new WebSocket('ws://127.0.0.1:{port}', ['viser-v{viser.__version__}']);
      ws.onopen = () => {{ window.result.opened = true; }};
      ws.onmessage = () => {{ window.result.messages += 1; }};
      ws.onclose = () => {{ window.result.closed = true; }};
    </script></body></html>""".encode()

    class Attacker(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.end_headers()
            self.wfile.write(page_html)

        def log_message(self, *args):
            pass

    attacker = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Attacker)
    threading.Thread(target=attacker.serve_forever, daemon=True).start()
    try:
        with headless_browser() as browser:
            evil = new_page(browser)
            evil.goto(f"http://localhost:{attacker.server_address[1]}/")
            evil.wait_for_function("() => window.result.closed", timeout=20_000)
            assert evil.evaluate("window.result") == {"messages": 0, "closed": True, "opened": False}

            user = new_page(browser)
            user.goto(f"http://127.0.0.1:{port}/")
            wait_connected(user)
            user.get_by_role("button", name="Step", exact=True).wait_for(timeout=30_000)  # its controls arrive
    finally:
        attacker.shutdown()


def test_allow_host_adds_a_proxys_name():
    request = lambda **headers: SimpleNamespace(headers=headers)  # noqa: E731
    guard = SameOriginGuard("127.0.0.1", ("lab-proxy.example",))
    assert guard.refusal(request(Host="lab-proxy.example")) is None
    assert guard.refusal(request(Host="lab-proxy.example", Origin="https://lab-proxy.example", Upgrade="websocket")) is None
    refused = guard.refusal(request(Host="other.example"))
    assert refused.status == 403 and "--allow-host other.example" in refused.text


@pytest.mark.parametrize("name", ["http://lab-pc/", "a b", "[::1"])
def test_a_bad_allow_host_is_one_line(name):
    process = run_cli("serve", "--port", "0", "--allow-host", name, env=clean_env(), timeout=60)
    assert_one_line_error(process, "--allow-host")
