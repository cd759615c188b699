"""A console stopped after a tab was connected can be started again at once on the same port.

The stopped server closes its connections first, so they linger in TIME_WAIT for about 60 s;
the start-up check that the port is free used to bind without SO_REUSEADDR and refused the
restart ("already in use") for that whole minute. A port another console still listens on must
still be refused."""

from __future__ import annotations

import asyncio
import socket

from vlmnav_app.testing.console import ConsoleProcess

from tests.conftest import run_cli

from .conftest import assert_one_line_error, clean_env


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def connect_a_tab(port: int) -> None:
    """A websocket as viser's page opens it; it receives the state and stays open."""
    from websockets.asyncio.client import connect

    import viser

    async def attempt():
        async with connect(f"ws://127.0.0.1:{port}/", subprotocols=[f"viser-v{viser.__version__}"],
                           open_timeout=10) as ws:
            await asyncio.wait_for(ws.recv(), 10)

    asyncio.run(attempt())


def time_wait_on(port: int) -> bool:
    """Does the kernel hold a TIME_WAIT connection with local port `port` (/proc/net/tcp)?"""
    wanted = f":{port:04X}"
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = open(table).read().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            fields = row.split()
            if fields[1].endswith(wanted) and fields[3] == "06":  # 06 = TIME_WAIT
                return True
    return False


def test_a_restart_on_the_same_port_right_after_a_stop_is_served(tmp_path):
    port = free_port()
    args = ["--port", str(port), "--vlm", "oracle", "--scene", "compact_flat"]
    with ConsoleProcess(args, tmp_path / "first", env=clean_env()) as first:
        connect_a_tab(first.port)
        connect_a_tab(first.port)
    assert time_wait_on(port), "no connection lingers in TIME_WAIT: the test proves nothing"
    with ConsoleProcess(args, tmp_path / "second", env=clean_env()) as second:
        assert second.port == port
        connect_a_tab(port)
        # While it listens, a third console on that port is refused with one line.
        assert_one_line_error(run_cli("serve", *args, env=clean_env(), timeout=90), "already in use")
