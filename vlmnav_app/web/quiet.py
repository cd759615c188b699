"""Import pybullet without its banner.

pybullet's C extension prints "pybullet build time: ..." on import, straight to the process's
file descriptors (not through Python's sys.stdout), so redirect_stdout cannot catch it. The
console imports it once at start-up with fds 1 and 2 pointed at /dev/null; C's stdio buffers
are flushed before the descriptors are restored, so nothing leaks out later either. Anything
else printed during that import is lost, which is why this wraps one import and nothing more.
"""

from __future__ import annotations

import ctypes
import os
import sys


def import_pybullet_quietly() -> None:
    if "pybullet" in sys.modules:
        return
    for stream in (sys.stdout, sys.stderr):
        stream.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        try:
            import pybullet  # noqa: F401
        finally:
            _flush_c_stdio()
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for descriptor in (*saved, devnull):
            os.close(descriptor)


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)  # fflush(NULL): every C stdio output stream
    except (OSError, AttributeError):
        pass
