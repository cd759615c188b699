"""While a session asks a remote model, say how many requests are ahead of its own in the
backend's shared limiter (vlm/limiter.py: one per backend, across every session of the
process): "waiting for the model: 2 ahead". Offline policies have no limiter: nothing shown."""

from __future__ import annotations

import contextlib
import threading
from typing import Callable, Iterator

POLL_S = 0.2


def queue_text(ahead: int) -> str:
    return "waiting for the model: next in line" if ahead == 0 else f"waiting for the model: {ahead} ahead"


@contextlib.contextmanager
def watch_queue(backend, report: Callable[[str], None]) -> Iterator[None]:
    """Call `report(text)` each time the number ahead of `backend`'s requests changes."""
    limiter = getattr(backend, "limiter", None)
    if limiter is None or not hasattr(limiter, "ahead"):
        yield
        return
    done = threading.Event()

    def watch() -> None:
        shown = None
        while not done.wait(POLL_S):
            ahead = limiter.ahead(backend)
            if ahead is not None and ahead != shown:
                report(queue_text(ahead))
            shown = ahead

    thread = threading.Thread(target=watch, name="model-queue", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()
