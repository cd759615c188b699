"""Give a freed per-client session's memory back to the system (issue 25, item 6).

Measured (docs/RELIABILITY.md, "Round three"): 30 sessions opened and freed left no session,
ConsoleApp, EpisodeSession or viser client alive, yet the server's RSS stayed ~590 MB above its
start. The memory was free inside glibc's malloc: a session is built and drawn on viser's
thread pool (32 threads), each thread allocates from its own malloc arena, and glibc gives an
arena's free pages back only from its top. `malloc_trim(0)` returns the free pages of every
arena; after it the same soak ended below its start. So each freed session is followed by a
collection (the session's reference cycles) and a trim. Not glibc (musl, macOS): nothing to do.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import threading

log = logging.getLogger(__name__)

_lock = threading.Lock()  # one trim at a time: two at once only walk the same arenas twice


def _malloc_trim():
    name = ctypes.util.find_library("c")
    try:
        return getattr(ctypes.CDLL(name), "malloc_trim", None) if name else None
    except OSError:
        return None


_TRIM = _malloc_trim()


def release_freed_memory() -> None:
    """Collect cycles, then hand free malloc pages back to the system (glibc only)."""
    with _lock:
        gc.collect()
        if _TRIM is not None:
            try:
                _TRIM(0)
            except Exception:  # never let bookkeeping take the host down
                log.debug("malloc_trim failed", exc_info=True)
