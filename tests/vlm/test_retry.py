import random
from datetime import datetime, timedelta, timezone
from email.utils import format_datetime

import pytest

from vlmnav_app.vlm.retry import Failure, RetryPolicy, call_with_retries, parse_retry_after


class FakeClock:
    """Time that only moves when the retry loop sleeps."""

    def __init__(self):
        self.now = 0.0
        self.slept: list[float] = []

    def sleep(self, seconds):
        self.slept.append(seconds)
        self.now += seconds

    def __call__(self):
        return self.now


class Flaky:
    """Fails with the given failures in order, then returns 'ok'."""

    def __init__(self, *failures):
        self.failures = list(failures)
        self.calls = 0

    def __call__(self):
        self.calls += 1
        if self.failures:
            raise RuntimeError(self.failures.pop(0))
        return "ok"


def classify_as(failures):
    by_message = {f.message: f for f in failures}
    return lambda error: by_message[str(error)]


def run(attempt, failures, policy, clock):
    return call_with_retries(attempt, classify_as(failures), policy, sleep=clock.sleep, clock=clock)


def test_parse_retry_after_seconds_dates_and_garbage():
    now = datetime(2026, 1, 1, 12, 0, 0, tzinfo=timezone.utc)
    assert parse_retry_after("7", now) == 7.0
    assert parse_retry_after(" 2.5 ", now) == 2.5
    assert parse_retry_after(format_datetime(now + timedelta(seconds=30), usegmt=True), now) == pytest.approx(30.0)
    assert parse_retry_after(format_datetime(now - timedelta(seconds=30), usegmt=True), now) == 0.0
    assert parse_retry_after("soon", now) is None
    assert parse_retry_after(None, now) is None
    assert parse_retry_after("-3", now) == 0.0


def test_transient_failures_are_retried_until_success():
    clock = FakeClock()
    failures = [Failure("HTTP 429", True), Failure("HTTP 500", True)]
    attempt = Flaky("HTTP 429", "HTTP 500")
    outcome = run(attempt, failures, RetryPolicy(seed=1), clock)
    assert outcome.value == "ok" and outcome.error is None
    assert outcome.attempts == 3 and attempt.calls == 3
    assert outcome.delays_s == clock.slept and len(clock.slept) == 2


def test_permanent_failure_is_not_retried():
    clock = FakeClock()
    outcome = run(Flaky("HTTP 400"), [Failure("HTTP 400", False)], RetryPolicy(), clock)
    assert outcome.value is None and outcome.error == "HTTP 400" and outcome.attempts == 1
    assert clock.slept == []


def test_backoff_grows_exponentially_within_jitter_and_cap():
    policy = RetryPolicy(max_attempts=6, initial_delay_s=1.0, multiplier=2.0, max_delay_s=5.0, jitter=0.25, seed=3)
    clock = FakeClock()
    outcome = run(Flaky(*["busy"] * 10), [Failure("busy", True)], policy, clock)
    assert outcome.attempts == 6 and "gave up after 6 attempts" in outcome.error
    for k, delay in enumerate(clock.slept, start=1):
        base = min(5.0, 2.0 ** (k - 1))
        assert 0.75 * base <= delay <= 1.25 * base


def test_seeded_jitter_is_reproducible_and_seeds_differ():
    def delays(seed):
        clock = FakeClock()
        run(Flaky(*["busy"] * 3), [Failure("busy", True)], RetryPolicy(seed=seed), clock)
        return clock.slept

    assert delays(11) == delays(11)
    assert delays(11) != delays(12)


def test_retry_after_is_honoured_as_a_minimum():
    clock = FakeClock()
    failures = [Failure("HTTP 429", True, retry_after_s=9.0)]
    outcome = run(Flaky("HTTP 429"), failures, RetryPolicy(initial_delay_s=0.1, seed=0), clock)
    assert outcome.value == "ok" and clock.slept == [9.0]


def test_retry_after_longer_than_allowed_ends_the_call():
    clock = FakeClock()
    failures = [Failure("HTTP 429", True, retry_after_s=3600.0)]
    outcome = run(Flaky("HTTP 429"), failures, RetryPolicy(max_retry_after_s=60.0), clock)
    assert outcome.value is None and "3600 s" in outcome.error and clock.slept == []


def test_total_budget_stops_retrying():
    clock = FakeClock()
    policy = RetryPolicy(max_attempts=100, initial_delay_s=10.0, max_delay_s=10.0, jitter=0.0, max_total_s=35.0)
    outcome = run(Flaky(*["busy"] * 100), [Failure("busy", True)], policy, clock)
    assert clock.now <= 35.0 and outcome.attempts == 4 and "budget" in outcome.error


def test_policy_validates_its_numbers():
    with pytest.raises(ValueError):
        RetryPolicy(max_attempts=0)
    with pytest.raises(ValueError):
        RetryPolicy(jitter=1.5)
    assert RetryPolicy(jitter=0.0).backoff_s(3, random.Random(0)) == 4.0
