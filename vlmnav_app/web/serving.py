"""What every `serve`-like command (the console, the replay, a study) shares: whether its port
is free before it starts, and its end: wait for Ctrl-C (or SIGTERM / SIGHUP, which
`stop_signals.py` turns into one), then close what was served, whatever happened."""

from __future__ import annotations

import socket
import time
from typing import Callable


def port_is_free(host: str, port: int) -> bool:
    """Can a server listen on host:port now? SO_REUSEADDR as the server itself binds (asyncio
    sets it): connections of a console that just stopped linger in TIME_WAIT for about 60 s and
    must not block a restart, while a port another server listens on is still refused."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError:
            return False
    return True


def serve_until_interrupted(close: Callable[[], None]) -> int:
    print("  press Ctrl+C to stop", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        print("stopping")
    finally:
        close()
    return 0
