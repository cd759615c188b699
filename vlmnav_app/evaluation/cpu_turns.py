"""Episodes in flight in one process take turns at the CPU, and give theirs up while the model
is asked.

`eval --concurrency N` runs N episodes in threads of one process. Left to the interpreter, the
threads that hold work share the GIL round-robin (a switch every 5 ms), so a burst of answers
that arrives together is worked off together: every one of those steps finishes late, at about
the same moment, and all of them then wait for the model at once while the CPU has nothing to
do. Step after step the episodes stay in lock-step, and the process alternates between a
crowded CPU and an idle one.

In turns, first come first served, a step runs its CPU part (propose, move, render, records)
to the end before the next episode's begins; the first answers' steps are done and back at the
model while later ones are still being worked on, so the waits of some episodes overlap the
work of others and the CPU stays busy. 64 episodes in flight on 2 cores with a 1.0 s model:
docs/BENCHMARKS.md. An episode's numbers depend only on its seed, never on the order the turns
go in.

One turn per process: a second would only bring back the sharing of the GIL. The model's
calls (their own threads, `BaseAgent.decide`) run outside the turns: they mostly wait.
"""

from __future__ import annotations

import threading
from collections import deque
from contextlib import contextmanager
from typing import Iterator


class CpuTurns:
    """A first-come-first-served turn at the CPU for the threads of one process: a ticket queue,
    the turn handed straight to the longest waiter (a plain lock or semaphore lets a thread
    that just arrived barge in ahead of those already waiting)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._held = False
        self._queue: deque[threading.Lock] = deque()

    @property
    def held(self) -> bool:
        return self._held

    @property
    def waiting(self) -> int:
        """How many threads are queued for the turn."""
        return len(self._queue)

    def _take(self) -> None:
        with self._lock:
            if not self._held:
                self._held = True
                return
            ticket = threading.Lock()
            ticket.acquire()
            self._queue.append(ticket)
        ticket.acquire()  # released by the thread that hands the turn over (held stays True)

    def _give(self) -> None:
        with self._lock:
            if self._queue:
                self._queue.popleft().release()
            else:
                self._held = False

    @contextmanager
    def turn(self) -> Iterator[None]:
        """Hold the turn for the block (an episode's whole run, less its `away` parts)."""
        self._take()
        try:
            yield
        finally:
            self._give()

    @contextmanager
    def away(self) -> Iterator[None]:
        """Give the turn up for the block (the model is being asked) and queue for it again."""
        self._give()
        try:
            yield
        finally:
            self._take()
