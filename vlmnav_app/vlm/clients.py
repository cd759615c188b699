"""SDK clients shared by every backend object of the process with the same key and options.

A backend is built per episode (its retry jitter and usage are the episode's), but its SDK
client need not be: building a google-genai or openai client loads the system's CA bundle into
fresh SSL contexts (about 60 ms for genai's two) and starts an empty connection pool, so a
client per episode spent that on every episode of an `eval` and opened new connections for
each. The SDKs' clients are safe to call from several threads (the action and stop calls of a
step already share one), so one client per (SDK, key, endpoint, options) serves them all.

    client = shared_client(("gemini", key_digest(api_key), base_url, ...), lambda: genai.Client(...))

The cache holds a few clients at most (a process talks to one or two endpoints); the oldest
one is dropped, not closed, when it is full, since a backend may still be using it.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from typing import Any, Callable, Hashable

MAX_SHARED_CLIENTS = 8

_clients: OrderedDict[Hashable, Any] = OrderedDict()
_building: dict[Hashable, threading.Lock] = {}
_lock = threading.Lock()


def key_digest(api_key: str | None) -> str:
    """What the cache keys on instead of the key itself (the key stays in one place)."""
    return hashlib.sha256((api_key or "").encode()).hexdigest()


def shared_client(key: Hashable, build: Callable[[], Any]) -> Any:
    """The process's client for `key`, built by `build()` the first time. The 64 episodes of an
    `eval --concurrency 64` start at once: one of them builds, the others wait for its client
    (a build per waiting thread would load the CA bundle 64 times)."""
    with _lock:
        building = _building.setdefault(key, threading.Lock())
    with building:  # per key: a slow build holds back no other endpoint
        with _lock:
            client = _clients.get(key)
            if client is not None:
                _clients.move_to_end(key)
                return client
        client = build()
        with _lock:
            _clients[key] = client
            while len(_clients) > MAX_SHARED_CLIENTS:
                dropped, _ = _clients.popitem(last=False)
                _building.pop(dropped, None)
            return client


def forget_shared_clients() -> None:
    """Drop every cached client (tests that need a client built afresh)."""
    with _lock:
        _clients.clear()
        _building.clear()
