"""A worker a core computes in the threads that ask.

With `eval --workers W` and W at least the cores, the other workers are the parallelism: a
library's own threads would only hand the same cores to and fro, and the spin of their wait
after each small job burns the CPU another worker needs. So each such worker has

- llvmpipe draw in the thread that asks (`sim/render_gl.py` draw_in_calling_thread: 6.7 against
  8.4 ms of CPU a 512x288 frame on 2 cores), and
- OpenCV run its parallel loops in the calling thread: on 2 cores a colour conversion in two
  threads took 0.04 ms of CPU, and then kept the second thread spinning through the next
  0.8 ms JPEG encode (1.7 against 0.9 ms of CPU for the pair).

A user's own choice (LP_NUM_THREADS, OPENCV_FOR_THREADS_NUM) is kept.
"""

from __future__ import annotations

import os

OPENCV_THREADS_ENV = "OPENCV_FOR_THREADS_NUM"


def workers_compute_in_caller(workers: int, cores: int) -> bool:
    """A worker per core or more."""
    return workers >= max(1, cores)


def compute_in_calling_threads() -> None:
    """Call before this process's first GL context (llvmpipe reads its setting then)."""
    from ..sim.render_gl import draw_in_calling_thread

    draw_in_calling_thread()
    if OPENCV_THREADS_ENV not in os.environ:
        import cv2

        cv2.setNumThreads(1)
