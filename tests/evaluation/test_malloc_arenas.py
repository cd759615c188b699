"""limit_malloc_arenas: the episode threads of one process share two malloc arenas."""

from __future__ import annotations

import ctypes.util
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or not ctypes.util.find_library("c"),
                                reason="glibc's arenas")

SCRIPT = """
import ctypes, ctypes.util, sys, threading
import numpy as np
from vlmnav_app.evaluation.malloc_arenas import limit_malloc_arenas
if sys.argv[1] == "limit":
    assert limit_malloc_arenas()
held, ready = [], threading.Barrier(8)
def episode():
    ready.wait()  # all at once, as the episodes of eval --concurrency start
    held.append(np.ones(300_000))  # an image's worth, from malloc
threads = [threading.Thread(target=episode) for _ in range(8)]
[t.start() for t in threads]
[t.join() for t in threads]
ctypes.CDLL(ctypes.util.find_library("c")).malloc_stats()  # one "Arena N:" block per arena, on stderr
"""


def arenas(mode: str) -> int:
    done = subprocess.run([sys.executable, "-c", SCRIPT, mode],
                          capture_output=True, text=True, timeout=120, check=True)
    return sum(line.startswith("Arena ") for line in done.stderr.splitlines())


def test_episode_threads_share_two_arenas_when_limited():
    assert arenas("limit") <= 2
    assert arenas("free") > 2  # the same threads without the limit: an arena each
