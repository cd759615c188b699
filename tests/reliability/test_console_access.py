"""A console bound to every interface (`--host 0.0.0.0`) needs an access token: without it a
browser gets neither the page nor any websocket message; with it, the console. Connections go
to the loopback address only."""

from __future__ import annotations

import asyncio

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.testing.console import ConsoleProcess

from tests.conftest import run_cli

from .conftest import assert_one_line_error, clean_env

TOKEN = "T0ken-for-the-test_1"
browser_only = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")


def test_a_non_loopback_host_without_a_token_is_refused():
    process = run_cli("serve", "--host", "0.0.0.0", "--port", "0", env=clean_env(), timeout=60)
    assert_one_line_error(process, "--token", "VLMNAV_TOKEN")


def test_a_weak_token_is_refused():
    process = run_cli("serve", "--host", "0.0.0.0", "--port", "0", env=clean_env(VLMNAV_TOKEN="abc"), timeout=60)
    assert_one_line_error(process, "at least 8")


def handshake_status(port: int, cookie: str | None = None, path: str = "/") -> int | None:
    """Open viser's websocket as its page does; the HTTP status if refused, None if accepted."""
    from websockets.asyncio.client import connect
    from websockets.exceptions import InvalidStatus

    import viser

    async def attempt():
        headers = {"Cookie": cookie} if cookie else None
        try:
            async with connect(f"ws://127.0.0.1:{port}{path}", subprotocols=[f"viser-v{viser.__version__}"],
                               additional_headers=headers, open_timeout=10) as ws:
                await asyncio.wait_for(ws.recv(), 10)  # an accepted client gets the state at once
                return None
        except InvalidStatus as refused:
            return refused.response.status_code

    return asyncio.run(attempt())


@browser_only
def test_the_token_is_required_by_the_page_and_the_websocket(tmp_path):
    with ConsoleProcess(["--host", "0.0.0.0", "--port", "0", "--token", TOKEN, "--vlm", "oracle"],
                        tmp_path / "logs", env=clean_env()) as console:
        stdout, stderr = console.output()
        assert f"?token={TOKEN}" in console.url, stdout
        assert "warning: --host 0.0.0.0" in stderr
        port = console.port
        base = f"http://127.0.0.1:{port}/"

        # The websocket without the token, with a wrong one, with the right one in a cookie.
        assert handshake_status(port) == 401
        assert handshake_status(port, cookie=f"vlmnav_token_{port}=wrong-token-1") == 401
        assert handshake_status(port, cookie=f"vlmnav_token_{port}={TOKEN}") is None

        with headless_browser() as browser:
            stranger = new_page(browser)
            frames = []
            stranger.on("websocket", lambda ws: ws.on("framereceived", frames.append))
            response = stranger.goto(base)
            assert response.status == 401
            stranger.goto(base + "?token=not-the-token")
            body = stranger.inner_text("body")
            assert "access token required" in body
            assert stranger.get_by_role("button", name="Step", exact=True).count() == 0
            stranger.wait_for_timeout(1000)
            assert frames == []  # not one scene or GUI message

            user = new_page(browser)
            received = []
            user.on("websocket", lambda ws: ws.on("framereceived", received.append))
            response = user.goto(base + f"?token={TOKEN}")
            assert response.status == 200
            wait_connected(user)
            user.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)
            assert received  # the console's state arrived
            user.reload()  # the cookie alone is enough from now on, in this browser only
            user.get_by_role("button", name="Step", exact=True).wait_for(timeout=60_000)

            assert new_page(browser).goto(base).status == 401  # another browser profile: still refused
        stdout, stderr = console.output()
        assert "Traceback" not in stderr
        assert "pybullet build time" not in stdout + stderr  # imported with its banner silenced


@pytest.mark.parametrize("args", [["--help"], ["serve", "--help"]])
def test_help_does_not_import_pybullet(args):
    process = run_cli(*args, env=clean_env(), timeout=60)
    assert process.returncode == 0 and "--help" in process.stdout
    assert "pybullet" not in process.stdout + process.stderr
