"""The one limiter per backend, through the real Gemini SDK against the loopback fake server:
concurrent calls never exceed the limit, and a 429's Retry-After holds back every call."""

import threading
import time

import numpy as np

from vlmnav_app.vlm.gemini import GeminiBackend, GeminiSettings
from vlmnav_app.vlm.limiter import CallLimits, shared_limiter
from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply

from tests.conftest import wait_until

IMAGE = np.zeros((16, 16, 3), np.uint8)


class CountingResponder:
    def __init__(self, delay_s: float):
        self.delay_s, self.now, self.peak, self.arrivals = delay_s, 0, 0, []
        self.lock = threading.Lock()

    def __call__(self, request) -> Reply:
        with self.lock:
            self.arrivals.append(time.monotonic())
            self.now += 1
            self.peak = max(self.peak, self.now)
        time.sleep(self.delay_s)
        with self.lock:
            self.now -= 1
        return Reply(text="{'action': 1}")


def backend(server, limits, retry=RetryPolicy(max_attempts=3, seed=0)) -> GeminiBackend:
    return GeminiBackend(GeminiSettings(base_url=server.url, limits=limits, retry=retry), api_key="test-key")


def call_all(backends) -> list:
    results = [None] * len(backends)

    def call(i):
        results[i] = backends[i].generate([IMAGE], "Which action?")

    threads = [threading.Thread(target=call, args=(i,)) for i in range(len(backends))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(60)
    return results


def test_concurrent_calls_never_exceed_the_limit_across_backend_objects():
    responder = CountingResponder(delay_s=0.2)
    with FakeVLMServer(responder) as server:
        limits = CallLimits(max_concurrent=3)
        # Eight backend objects (eight episodes' backends): one limiter between them.
        backends = [backend(server, limits) for _ in range(8)]
        results = call_all(backends)
    assert all(r is not None and r.error is None for r in results)
    assert len(responder.arrivals) == 8
    assert responder.peak == 3  # the limit, reached (so the calls did run at once) and never passed
    assert len({id(b.limiter) for b in backends}) == 1


def test_without_a_limit_the_calls_all_overlap():
    responder = CountingResponder(delay_s=0.5)
    with FakeVLMServer(responder) as server:
        results = call_all([backend(server, CallLimits()) for _ in range(6)])
    assert all(r.error is None for r in results)
    assert responder.peak == 6  # so the test above would see more than 3 without the limiter


def test_a_retry_after_holds_back_every_call_to_the_backend():
    responder = CountingResponder(delay_s=0.0)
    with FakeVLMServer(responder) as server:
        server.script(Reply(status=429, headers={"Retry-After": "1"}))
        limits = CallLimits(max_concurrent=4, requests_per_minute=6000)
        first, second = backend(server, limits), backend(server, limits)
        results = {}
        thread = threading.Thread(target=lambda: results.setdefault("first", first.generate([IMAGE], "?")))
        thread.start()
        wait_until(lambda: first.limiter.paused_until() > 0, "the 429 to pause the limiter", 30)
        paused_until = first.limiter.paused_until()
        results["second"] = second.generate([IMAGE], "?")  # another episode's call, after the 429
        thread.join(30)
    assert results["first"].error is None and results["first"].attempts == 2
    assert results["first"].retry_delays_s[0] >= 1.0
    assert results["second"].error is None and results["second"].attempts == 1
    # The server saw: the 429'd call, then nothing until the pause was over.
    assert len(server.requests) == 3
    assert min(responder.arrivals) >= paused_until - 1e-3


def test_the_rate_spaces_request_starts():
    clock = {"t": 0.0}
    slept = []

    def sleep(seconds):
        slept.append(seconds)
        clock["t"] += seconds

    from vlmnav_app.vlm.limiter import CallLimiter

    limiter = CallLimiter(CallLimits(requests_per_minute=120), clock=lambda: clock["t"], sleep=sleep)
    starts = []
    for _ in range(4):
        with limiter.slot():
            starts.append(clock["t"])
    assert starts == [0.0, 0.5, 1.0, 1.5]


def test_bad_limits_are_one_line_errors():
    import pytest

    from vlmnav_app.errors import UserError

    with pytest.raises(UserError, match="--vlm-max-concurrent"):
        CallLimits(max_concurrent=0)
    with pytest.raises(UserError, match="--vlm-rpm"):
        CallLimits(requests_per_minute=0)
    assert shared_limiter("gemini", "x", CallLimits(2)) is shared_limiter("gemini", "x", CallLimits(2))
