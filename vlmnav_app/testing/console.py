"""Helpers for tests of the console: `vlmnav-app serve` in a subprocess, as a user starts it
(its output, its exit status, a kill -9), and an in-process app on a free port."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from vlmnav_app.console.app import ConsoleApp
from vlmnav_app.web.server_pieces import quiet_server
from vlmnav_app.web.serve_settings import console_settings

URL_LINE = re.compile(r"VLMnav console: (http://\S+)")


class ConsoleProcess:
    """`with ConsoleProcess(["--port", "0", ...], log_dir) as console: console.url ...`

    stdout and stderr go to files in `log_dir` (read them with `output()`); the URL is the one
    the console printed. On exit the process is stopped (SIGINT, then SIGKILL)."""

    def __init__(self, args: list[str], log_dir: Path, env: dict | None = None, cwd: Path | None = None,
                 start_timeout_s: float = 90.0):
        self.args = ["serve", *args]
        self.log_dir = Path(log_dir)
        self.env = dict(os.environ if env is None else env, PYTHONUNBUFFERED="1")
        self.cwd = cwd
        self.start_timeout_s = start_timeout_s
        self.process: subprocess.Popen | None = None
        self.url = ""

    @property
    def port(self) -> int:
        found = re.search(r":(\d+)", self.url.split("//", 1)[1])
        assert found is not None, self.url  # the console prints its URL with the port it bound
        return int(found.group(1))

    def __enter__(self) -> "ConsoleProcess":
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self._stdout = open(self.log_dir / "stdout.txt", "wb")
        self._stderr = open(self.log_dir / "stderr.txt", "wb")
        self.process = subprocess.Popen([sys.executable, "-m", "vlmnav_app", *self.args], cwd=self.cwd,
                                        env=self.env, stdout=self._stdout, stderr=self._stderr)
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline:
            found = URL_LINE.search(self.output()[0])
            if found:
                self.url = found.group(1)
                return self
            if self.process.poll() is not None:
                self.__exit__(None, None, None)
                raise RuntimeError(f"the console exited ({self.process.returncode}): {self.output()}")
            time.sleep(0.1)
        self.__exit__(None, None, None)
        raise RuntimeError(f"the console printed no URL in {self.start_timeout_s:.0f} s: {self.output()}")

    def output(self) -> tuple[str, str]:
        read = lambda name: (self.log_dir / name).read_bytes().decode("utf-8", "replace")  # noqa: E731
        return read("stdout.txt"), read("stderr.txt")

    def kill(self) -> None:
        """SIGKILL: no clean-up code of the console runs."""
        assert self.process is not None, "kill() inside the with block"
        os.kill(self.process.pid, signal.SIGKILL)
        self.process.wait(10)

    def __exit__(self, *exc) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(10)
        self._stdout.close()
        self._stderr.close()


@contextmanager
def console_app(**overrides) -> Iterator:
    """An in-process ConsoleApp on a free loopback port (oracle, auto mode, seed 5 unless
    overridden), closed on exit."""
    values = dict(port=0, vlm="oracle", mode="auto", seed=5)
    values.update(overrides)
    app = ConsoleApp(console_settings(**values), server=quiet_server("127.0.0.1", 0))
    try:
        yield app
    finally:
        app.close()
