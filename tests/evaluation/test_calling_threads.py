"""compute_in_calling_threads: an eval worker per core runs OpenCV's loops in the thread that asks."""

from __future__ import annotations

import os
import subprocess
import sys

SCRIPT = """
import sys
import cv2
before = cv2.getNumThreads()
from vlmnav_app.evaluation.calling_threads import compute_in_calling_threads
compute_in_calling_threads()
print(before, cv2.getNumThreads())
"""


def _opencv_threads(env: dict) -> tuple[int, int]:
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0, done.stderr
    before, after = done.stdout.split()[-2:]
    return int(before), int(after)


def test_a_worker_per_core_runs_opencv_in_the_calling_thread_unless_the_user_chose():
    env = {k: v for k, v in os.environ.items() if k not in ("OPENCV_FOR_THREADS_NUM", "LP_NUM_THREADS")}
    before, after = _opencv_threads(env)
    assert after == 1
    if os.cpu_count() and os.cpu_count() > 1:
        assert before > 1  # OpenCV's own default here: a thread a core
    assert _opencv_threads({**env, "OPENCV_FOR_THREADS_NUM": "2"}) == (2, 2)  # the user's choice
