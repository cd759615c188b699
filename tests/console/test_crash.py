"""kill -9 of a recording console mid-episode: what is on disk stays readable."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

from vlmnav_app.core.recorder import DECISIONS_FILE
from vlmnav_app.console.report import load_recording, summarise

DRIVER = textwrap.dedent(
    """
    import sys
    from vlmnav_app.console.app import ConsoleApp
    from vlmnav_app.web.server_pieces import quiet_server
    from vlmnav_app.web.serve_settings import console_settings

    app = ConsoleApp(console_settings(port=0, vlm="oracle", mode="suggest", seed=0, max_steps=10_000,
                                     record_dir=sys.argv[1]), server=quiet_server("127.0.0.1", 0))
    while True:  # accept suggestions forever; the test kills this process
        if app.session.counters.done:
            app.new_episode().result()
        app.accept().result()
    """
)


def test_kill_minus_9_leaves_a_readable_recording(tmp_path):
    record = tmp_path / "rec"
    process = subprocess.Popen([sys.executable, "-c", DRIVER, str(record)],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        decisions = record / DECISIONS_FILE
        while time.monotonic() < deadline:
            if decisions.exists() and decisions.read_bytes().count(b"\n") >= 3:
                break
            assert process.poll() is None, "the console died on its own"
            time.sleep(0.05)
        else:
            raise AssertionError("no decisions were recorded in time")
        os.kill(process.pid, signal.SIGKILL)
        process.wait(10)
    finally:
        if process.poll() is None:
            process.kill()
    recording = load_recording(record)
    assert len(recording.decisions) >= 3 and recording.skipped_lines <= 1
    for decision in recording.decisions:  # every recorded line names images that exist
        for name in decision["images"].values():
            assert (record / name).stat().st_size > 0
    assert summarise(recording).overall.decisions == len(recording.decisions)
