"""Per-client sessions share one limiter per backend (vlm/limiter.py): with one request at a
time allowed, two sessions asking a real SDK against a loopback server at once are served one
after the other, the one behind is told how many requests are ahead of it, and a 429 costs no
decision."""

from __future__ import annotations

import threading
from dataclasses import replace

from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply, prompt_following

from tests.console.conftest import console_settings


def test_two_sessions_queue_on_one_model_budget_and_the_wait_is_shown(monkeypatch):
    monkeypatch.setenv("GEMINI_API_KEY", "test-key-shared-budget-1")
    slow = lambda request: replace(prompt_following(request), delay_s=0.6)  # noqa: E731
    with FakeVLMServer(responder=slow) as fake:
        fake.script(Reply(status=429, headers={"Retry-After": "0"}))  # the first request is rate-limited
        settings = console_settings(vlm="gemini", base_url=fake.url, vlm_max_concurrent=1, mode="manual")
        sessions = [EpisodeSession(replace(settings, seed=seed)) for seed in (1, 2, 3)]
        statuses = {0: [], 1: [], 2: []}
        for number, session in enumerate(sessions):
            session.load()
            session.on_status = lambda status, message, n=number: statuses[n].append(message)
        assert sessions[0].backend.limiter is sessions[1].backend.limiter  # one budget per backend

        threads = [threading.Thread(target=session.ask_vlm) for session in sessions]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=60)

        limiter = sessions[0].backend.limiter
        assert limiter.peak_in_flight == 1
        for session in sessions:
            assert session.pending.decision is not None and session.pending.decision.action is not None
        shown = [m for ms in statuses.values() for m in ms if m.startswith("waiting for the model")]
        assert any(m.endswith(" ahead") for m in shown), statuses  # "1 ahead", "2 ahead"
        calls = sum(len(s.pending.decision.record.calls) for s in sessions)
        assert len(fake.requests) == calls + 1  # the 429 was retried: every call got its answer
        for session in sessions:
            session.close()
