"""Retries for remote model calls: exponential backoff with jitter, Retry-After, a total budget.

The SDKs' own retries are switched off (Gemini: `HttpRetryOptions(attempts=1)`, OpenAI:
`max_retries=0`) so that this module is the one policy in force, the same for every backend,
and testable with a seeded random generator and an injected sleep.

Which failures are retried is the backend's call (it knows its SDK's exceptions): it turns an
exception into a `Failure` saying whether it is transient (429, 5xx, timeouts, connection errors)
and how long the server asked to wait.
"""

from __future__ import annotations

import email.utils
import math
import random
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Callable, Generic, TypeVar

T = TypeVar("T")

RETRYABLE_STATUS = frozenset({408, 409, 425, 429, 500, 502, 503, 504, 529})


@dataclass(frozen=True)
class RetryPolicy:
    """How long to keep trying one call.

    max_attempts:  attempts in all, the first included (1 = never retry).
    initial_delay_s, multiplier, max_delay_s: backoff before retry k is
                   min(max_delay_s, initial_delay_s * multiplier**(k-1)), then jittered.
    jitter:        the delay is multiplied by a uniform factor in [1 - jitter, 1 + jitter].
    max_retry_after_s: the longest server-requested wait (Retry-After) we accept; a longer one
                   ends the call with an error rather than blocking an episode.
    max_total_s:   wall-clock budget for all attempts and waits together; no retry starts
                   whose wait would end past it.
    seed:          seeds the jitter (None: a fresh random generator).
    """

    max_attempts: int = 5
    initial_delay_s: float = 1.0
    multiplier: float = 2.0
    max_delay_s: float = 20.0
    jitter: float = 0.25
    max_retry_after_s: float = 60.0
    max_total_s: float = 180.0
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.max_attempts < 1:
            raise ValueError("max_attempts must be at least 1")
        if not 0.0 <= self.jitter <= 1.0:
            raise ValueError("jitter must be in [0, 1]")

    def backoff_s(self, retry_number: int, rng: random.Random) -> float:
        """The jittered wait before retry `retry_number` (1 for the first retry)."""
        base = min(self.max_delay_s, self.initial_delay_s * self.multiplier ** (retry_number - 1))
        return max(0.0, base * rng.uniform(1.0 - self.jitter, 1.0 + self.jitter))


NO_RETRIES = RetryPolicy(max_attempts=1)


@dataclass(frozen=True)
class Failure:
    """One failed attempt, as the backend classified it. `message` must already be redacted."""

    message: str
    retryable: bool
    retry_after_s: float | None = None
    kind: str = "bad_response"  # one of protocol.ERROR_KINDS


@dataclass
class RetryOutcome(Generic[T]):
    value: T | None = None
    error: str | None = None  # the last failure's message when every attempt failed
    error_kind: str | None = None  # the last failure's kind (protocol.ERROR_KINDS)
    attempts: int = 0
    delays_s: list[float] = field(default_factory=list)  # the waits actually slept


def status_kind(code: int) -> str:
    """The error kind (protocol.ERROR_KINDS) of an HTTP error status."""
    if code == 429:
        return "rate_limited"
    if code in (401, 403):
        return "auth"
    if code == 408:
        return "timeout"
    if code >= 500:
        return "server_error"
    return "http_error"


def parse_retry_after(value: str | None, now: datetime | None = None) -> float | None:
    """Seconds to wait from a Retry-After header: delta-seconds or an HTTP date. None if absent
    or unreadable; never negative."""
    if value is None:
        return None
    value = value.strip()
    try:
        seconds = float(value)
    except ValueError:
        try:
            when = email.utils.parsedate_to_datetime(value)
        except (TypeError, ValueError, IndexError):
            return None
        if when.tzinfo is None:
            when = when.replace(tzinfo=timezone.utc)
        seconds = (when - (now or datetime.now(timezone.utc))).total_seconds()
    if not math.isfinite(seconds):
        return None
    return max(0.0, seconds)


def call_with_retries(
    attempt: Callable[[], T],
    classify: Callable[[BaseException], Failure],
    policy: RetryPolicy,
    *,
    sleep: Callable[[float], None] = time.sleep,
    clock: Callable[[], float] = time.monotonic,
    rng: random.Random | None = None,
) -> RetryOutcome[T]:
    """Run `attempt` until it returns or the policy gives up. Never raises for failures that
    `classify` accepts; exceptions it re-raises (programming errors) propagate."""
    rng = rng or random.Random(policy.seed)
    outcome: RetryOutcome[T] = RetryOutcome()
    started = clock()
    while True:
        outcome.attempts += 1
        try:
            outcome.value = attempt()
            outcome.error = outcome.error_kind = None
            return outcome
        except Exception as error:  # noqa: BLE001 - classify decides what is a model fault
            failure = classify(error)
        outcome.error, outcome.error_kind = failure.message, failure.kind
        if not failure.retryable:
            return outcome
        if outcome.attempts >= policy.max_attempts:
            if outcome.attempts > 1:
                outcome.error = f"{failure.message} (gave up after {outcome.attempts} attempts)"
            return outcome
        delay = policy.backoff_s(outcome.attempts, rng)
        if failure.retry_after_s is not None:
            if failure.retry_after_s > policy.max_retry_after_s:
                outcome.error = (
                    f"{failure.message} (server asks to wait {failure.retry_after_s:.0f} s, "
                    f"more than the {policy.max_retry_after_s:.0f} s allowed)"
                )
                return outcome
            delay = max(delay, failure.retry_after_s)
        if clock() - started + delay > policy.max_total_s:
            outcome.error = f"{failure.message} (gave up: {policy.max_total_s:.0f} s budget spent)"
            return outcome
        sleep(delay)
        outcome.delays_s.append(delay)
