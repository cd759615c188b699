"""One job at a time, off the viser callback threads.

viser runs plain callbacks on a 32-thread pool, so two quick clicks (or two tabs) can call the
same callback at once. Every job that touches the episode goes through one `Worker`: it runs on
a single thread, and a job submitted while another runs is refused (the caller tells the user)
instead of queued, so a burst of clicks cannot pile up steps.
"""

from __future__ import annotations

import logging
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Callable

log = logging.getLogger(__name__)


class Worker:
    def __init__(self, on_busy: Callable[[bool], None] | None = None):
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="console-worker")
        self._lock = threading.Lock()
        self._jobs = 0  # submitted and not finished
        self._on_busy = on_busy

    @property
    def busy(self) -> bool:
        return self._jobs > 0

    def try_submit(self, job: Callable[[], Any], *, announce: bool = True, queue: bool = False) -> Future | None:
        """Run `job` on the worker thread, or return None when a job is already running.
        `queue=True` waits behind the running job instead (for settings such as the mode,
        which must not be lost). `announce` calls on_busy(True/False) around it."""
        with self._lock:
            if self._jobs and not queue:
                return None
            self._jobs += 1
        return self._executor.submit(self._run, job, announce)

    def _run(self, job: Callable[[], Any], announce: bool) -> Any:
        if announce and self._on_busy:
            self._on_busy(True)
        try:
            return job()
        finally:
            with self._lock:
                self._jobs -= 1
                idle = self._jobs == 0
            if announce and idle and self._on_busy:
                self._on_busy(False)

    def shutdown(self) -> None:
        self._executor.shutdown(wait=True, cancel_futures=True)
