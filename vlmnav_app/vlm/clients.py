"""SDK clients shared by the backend objects of the process with the same key and options.

A backend is built per episode (its retry jitter and usage are the episode's), but its SDK
client need not be: building a google-genai client costs ~90 ms of CPU (half of it loading the
system's CA bundle into fresh SSL contexts) and starts an empty connection pool, so a client per
episode spent that on every episode of an `eval` and reconnected for each. The SDKs' clients
are safe to call from several threads (the action and stop calls of a step already share one).

One client for all is not best either: httpx's pool scans its connections on every request, and
with the 128 calls of 64 episodes in flight in one pool that cost ~1 ms a call more than small
pools. So a key gets up to `WAYS` clients, handed out in turn: 64 episodes in flight share 8
clients of ~16 connections each.

    client = shared_client(("gemini", key_digest(api_key), base_url, ...), lambda: genai.Client(...))

The cache holds clients for a few keys (a process talks to one or two endpoints); the oldest
key's clients are dropped, not closed, when it is full, since a backend may still use them.
"""

from __future__ import annotations

import hashlib
import itertools
import threading
from collections import OrderedDict
from typing import Any, Callable, Hashable

MAX_SHARED_KEYS = 8
WAYS = 8  # clients per key


class _Slots:
    """A key's clients, built on first use of each slot, one build at a time per slot."""

    def __init__(self) -> None:
        self.turn = itertools.count()
        self.clients: list[Any] = [None] * WAYS
        self.locks = [threading.Lock() for _ in range(WAYS)]


_slots: OrderedDict[Hashable, _Slots] = OrderedDict()
_lock = threading.Lock()


def key_digest(api_key: str | None) -> str:
    """What the cache keys on instead of the key itself (the key stays in one place)."""
    return hashlib.sha256((api_key or "").encode()).hexdigest()


def shared_client(key: Hashable, build: Callable[[], Any]) -> Any:
    """One of the process's clients for `key` (the next in turn), built by `build()` the first
    time its slot is used. The episodes of an `eval --concurrency 64` start at once: a slot's
    first user builds, the others of that slot wait for its client (a build per waiting thread
    would load the CA bundle 64 times)."""
    with _lock:
        slots = _slots.get(key)
        if slots is None:
            slots = _slots[key] = _Slots()
            while len(_slots) > MAX_SHARED_KEYS:
                _slots.popitem(last=False)
        _slots.move_to_end(key)
        slot = next(slots.turn) % WAYS
    with slots.locks[slot]:
        if slots.clients[slot] is None:
            slots.clients[slot] = build()
        return slots.clients[slot]


def forget_shared_clients() -> None:
    """Drop every cached client (tests that need a client built afresh)."""
    with _lock:
        _slots.clear()
