"""Shared pieces of the reliability tests (the real CLI: tests/conftest.py): a canary key, a closed
port, a small real environment, and a fake VLM that answers in the method's format."""

from __future__ import annotations

import os
import socket
import subprocess
from collections import deque

import pytest

from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply, is_stop_question, valid_actions

# Must never appear in any output. Key-shaped ("sk-" + 20 characters), so that both the exact
# secret replacement and the key-shaped patterns of vlm.redact are in play. TAIL is a piece that
# no mask leaves behind.
CANARY = "sk-canary-7f3a9c2e41d8b6aa"
CANARY_TAIL = "7f3a9c2e41d8b6aa"

# Fast and bounded: two attempts, waits of 10-20 ms.
FAST_RETRY = RetryPolicy(max_attempts=2, initial_delay_s=0.01, max_delay_s=0.02, max_retry_after_s=5.0, seed=3)
TIMEOUT_S = 0.4  # per attempt; a fault that should time out sleeps longer than this

# A small camera: the method runs the same at any resolution, and rendering stays cheap.
SMALL_WIDTH, SMALL_HEIGHT = 160, 90


def clean_env(**extra: str) -> dict:
    """The current environment without any real key, plus `extra`."""
    env = {k: v for k, v in os.environ.items() if k not in ("GEMINI_API_KEY", "GOOGLE_API_KEY", "OPENAI_API_KEY")}
    env.update(extra)
    return env


def assert_one_line_error(process: subprocess.CompletedProcess, *words: str) -> str:
    """Exit 2, nothing on stdout, one `error: ...` line on stderr holding every word."""
    stderr = process.stderr.strip()
    assert process.returncode == 2, (process.returncode, process.stdout[-2000:], stderr[-2000:])
    assert "Traceback" not in process.stderr, stderr
    lines = [line for line in stderr.splitlines() if not line.startswith("pybullet build time")]
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


@pytest.fixture
def closed_port() -> int:
    """A loopback port nothing listens on (connection refused)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


@pytest.fixture(scope="session")
def small_env():
    """A real NavEnv on a bundled scene with a small camera, shared by the session."""
    from vlmnav_app.core.build import build_env
    from vlmnav_app.core.settings import EpisodeSettings
    from vlmnav_app.scenes import catalog

    env = build_env(catalog.load_named("compact_flat"), EpisodeSettings(width=SMALL_WIDTH, height=SMALL_HEIGHT))
    yield env
    env.close()


def first_valid_action(request) -> str:
    offered = valid_actions(request)
    assert offered, "the action prompt no longer states its valid actions"
    return offered[0]


def good_action(request) -> Reply:
    return Reply(text="Going on. {'action': %s}" % first_valid_action(request))


class ScriptedVLM:
    """Answers the stop question from `stop_replies` (then "not done") and the action question
    from `action_replies` in order (then the first valid action). One entry per HTTP request,
    so a fault that is retried needs one entry per attempt. An entry is a Reply, or a function
    of the request returning one (to answer with a number the prompt offers)."""

    def __init__(self, action_replies=(), stop_replies=()):
        self.actions = deque(action_replies)
        self.stops = deque(stop_replies)

    def __call__(self, request) -> Reply:
        if is_stop_question(request):
            entry = self.stops.popleft() if self.stops else Reply(text="A room. {'done': 0}")
        else:
            entry = self.actions.popleft() if self.actions else good_action
        return entry(request) if callable(entry) else entry

    @property
    def unused(self) -> int:
        return len(self.actions) + len(self.stops)


@pytest.fixture
def fake_server():
    with FakeVLMServer() as server:
        yield server
