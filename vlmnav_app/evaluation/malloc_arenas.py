"""Fewer malloc arenas for a process that runs many episodes at once in threads.

glibc gives each thread that allocates while the others hold their arena an arena of its own,
up to eight per core. The episodes in flight of `eval --concurrency N` each allocate and free a
few MB of images a step, so with N threads the freed buffers sat in 16 arenas, each keeping its
own free pages: with 2 workers of 32 episodes, 1.50 GB in all against 1.29 GB with two arenas,
at the same throughput (docs/BENCHMARKS.md). Called before the episode threads start; later
threads then share the arenas there are. A no-op where the C library is not glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util

M_ARENA_MAX = -8  # glibc's malloc.h
EPISODE_ARENAS = 2


def limit_malloc_arenas(count: int = EPISODE_ARENAS) -> bool:
    """Cap this process's malloc arenas at `count`; True when the C library took it."""
    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return mallopt(M_ARENA_MAX, int(count)) == 1
