"""The threads a step's model calls run in: one pool for the process, its threads kept.

A step asks the model more than once at a time (VLMnav: the action and the stop call; PIVOT: its
parallel calls and the stop call), each call in a thread of its own so that their waits overlap.
A pool made for each step started those threads and ended them again every step: with episodes
in flight, a thread start waits for the GIL (the new thread has to run to say it started), and
the starts and ends cost CPU. One pool for the process keeps its threads for the next step.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

# Threads are made only when no kept one is free; a call past this many at once queues in the
# pool. Far above what the limiters let through (`vlm/limiter.py`, `--vlm-max-concurrent`):
# 64 episodes in flight make 128 calls at once.
MAX_CALLS_AT_ONCE = 1024

_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def call_pool() -> ThreadPoolExecutor:
    """The process's pool for model calls (made on first use)."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(max_workers=MAX_CALLS_AT_ONCE, thread_name_prefix="vlm-call")
        return _pool
