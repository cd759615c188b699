"""What the remote backends (Gemini, OpenAI-compatible) share: encode, retry, account, never raise.

A subclass implements `_request` (one HTTP call through its SDK, returning an `Answer`) and
`_classify` (its SDK's exceptions -> `Failure`). Everything else - JPEG encoding, the retry
policy, latency, cost, turning blocked or empty answers into errors, scrubbing the key from
messages - happens here, once.
"""

from __future__ import annotations

import random
import threading
import time
from dataclasses import dataclass, field
from typing import Sequence, TypedDict

import numpy as np

from .images import EncodedImage, JpegSettings, encode_jpeg
from .limiter import CallLimits, shared_limiter
from .pricing import DEFAULT_PRICES, Price, estimate_cost, price_for
from .protocol import CallContext, SentImage, Usage, VLMResponse
from ..utf8_text import utf8_text
from .redact import redact
from .retry import Failure, RetryPolicy, call_with_retries


@dataclass(frozen=True)
class GenerationSettings:
    """Sampling settings; the defaults are the VLMnav code's Gemini settings."""

    temperature: float = 1.0
    top_p: float = 0.8
    top_k: int | None = 40  # None: not sent (OpenAI's API has no top_k)
    max_output_tokens: int = 500


@dataclass(frozen=True)
class RemoteSettings:
    """Settings every remote backend has. The API key is deliberately not one of them."""

    model: str
    base_url: str | None = None  # None: the provider's public endpoint
    timeout_s: float = 60.0  # per attempt
    retry: RetryPolicy = field(default_factory=RetryPolicy)
    jpeg: JpegSettings = field(default_factory=JpegSettings)
    generation: GenerationSettings = field(default_factory=GenerationSettings)
    prices: tuple[tuple[str, Price], ...] = DEFAULT_PRICES
    limits: CallLimits = field(default_factory=CallLimits)  # shared by every call (limiter.py)


@dataclass(frozen=True)
class Answer:
    """One successful HTTP exchange, before it is judged usable."""

    text: str
    input_tokens: int = 0
    output_tokens: int = 0
    model_version: str = ""
    finish_reason: str = ""
    blocked: str | None = None  # why the server withheld or refused the answer, if it did


class AnswerCounts(TypedDict):
    """The fields every `Answer` of one exchange shares, whatever its text (the SDKs' readers)."""

    input_tokens: int
    output_tokens: int
    model_version: str


class _CallFields(TypedDict):
    """The fields every `VLMResponse` of one call shares, answered or failed."""

    latency_s: float
    attempts: int
    images: tuple[SentImage, ...]
    retry_delays_s: tuple[float, ...]


class RemoteBackend:
    """Base class; see the module docstring."""

    name = "remote"
    privileged = False

    def __init__(self, settings: RemoteSettings, api_key: str | None):
        self.settings = settings
        self.model = settings.model
        self._secret = api_key
        # One generator for all calls (seeded by the policy) so a run's jitter is reproducible;
        # the lock keeps the concurrent action + stop calls from sharing it unsafely.
        self._rng = random.Random(settings.retry.seed)
        self._rng_lock = threading.Lock()
        self.limiter = shared_limiter(self.name, settings.base_url, settings.limits)

    def __repr__(self) -> str:  # never the key
        base = self.settings.base_url or "default endpoint"
        return f"{type(self).__name__}(model={self.model!r}, base_url={base!r})"

    # -- subclass hooks ---------------------------------------------------------------------
    def _request(self, images: list[EncodedImage], prompt: str, system: str) -> Answer:
        raise NotImplementedError

    def _classify(self, error: BaseException) -> Failure:
        raise NotImplementedError

    # -- the protocol -----------------------------------------------------------------------
    def generate(
        self,
        images: Sequence[np.ndarray],
        prompt: str,
        *,
        system: str = "",
        context: CallContext | None = None,  # ignored: real models see only images and text
    ) -> VLMResponse:
        started = time.monotonic()
        encoded = [encode_jpeg(image, self.settings.jpeg) for image in images]
        sent = tuple(SentImage(e.sha256, e.nbytes, e.width, e.height) for e in encoded)
        with self._rng_lock:
            rng = random.Random(self._rng.getrandbits(64))
        outcome = call_with_retries(
            lambda: self._limited_request(encoded, prompt, system),
            self._classify_and_pause,
            self.settings.retry,
            rng=rng,
        )
        common = _CallFields(
            latency_s=time.monotonic() - started,
            attempts=outcome.attempts,
            images=sent,
            retry_delays_s=tuple(outcome.delays_s),
        )
        if outcome.value is None:
            return VLMResponse(
                text="",
                error=self._scrub(outcome.error or "unknown failure"),
                error_kind=outcome.error_kind or "bad_response",
                **common,
            )
        return self._judge(outcome.value, common)

    def _judge(self, answer: Answer, common: _CallFields) -> VLMResponse:
        """Usable text, or the same fields with `error` saying why it is not."""
        model = self._scrub(answer.model_version) or self.model
        # Price by the version the server reports; fall back to the configured id (an alias).
        priced = model if price_for(model, self.settings.prices) else self.model
        usage = Usage(
            answer.input_tokens,
            answer.output_tokens,
            estimate_cost(priced, answer.input_tokens, answer.output_tokens, self.settings.prices),
        )
        error = kind = None
        if answer.blocked:
            error, kind = f"blocked: {answer.blocked}", "blocked"
        elif not answer.text.strip():
            reason = f" (finish reason {answer.finish_reason})" if answer.finish_reason else ""
            error, kind = f"empty answer{reason}", "empty"
        return VLMResponse(
            text=self._scrub(answer.text),
            usage=usage,
            model=model,
            error=self._scrub(error) if error else None,
            error_kind=kind,
            finish_reason=self._scrub(answer.finish_reason),
            **common,
        )

    def _limited_request(self, images: list[EncodedImage], prompt: str, system: str) -> Answer:
        with self.limiter.slot(owner=self):  # `limiter.ahead(backend)`: the console's queue line
            return self._request(images, prompt, system)

    def _classify_and_pause(self, error: BaseException) -> Failure:
        """A rate-limit answer that says how long to wait holds back every call to this backend."""
        failure = self._safe_classify(error)
        if failure.kind == "rate_limited" and failure.retry_after_s is not None:
            if failure.retry_after_s <= self.settings.retry.max_retry_after_s:
                self.limiter.pause(failure.retry_after_s)
        return failure

    def _safe_classify(self, error: BaseException) -> Failure:
        failure = self._classify(error)
        return Failure(self._scrub(failure.message), failure.retryable, failure.retry_after_s, failure.kind)

    def _scrub(self, text: str) -> str:
        """No key, and nothing UTF-8 cannot carry (a JSON answer's "\\ud800": utf8_text.py)."""
        return utf8_text(redact(text, [self._secret]))


def short(text: object, limit: int = 300) -> str:
    """One line, bounded: error bodies from servers can be pages of HTML."""
    line = " ".join(str(text).split())
    return line if len(line) <= limit else line[: limit - 3] + "..."


def classify_transport_error(error: BaseException) -> Failure:
    """Timeouts and connection failures (httpx / httpx2, used by both SDKs) are transient."""
    kind = type(error).__name__
    module = type(error).__module__.split(".")[0]
    if module in ("httpx", "httpx2"):
        if "Timeout" in kind:
            return Failure(f"timeout: {kind}: {short(error)}", retryable=True, kind="timeout")
        return Failure(f"connection error: {kind}: {short(error)}", retryable=True, kind="connection")
    if isinstance(error, TimeoutError):
        return Failure(f"timeout: {kind}: {short(error)}", retryable=True, kind="timeout")
    if isinstance(error, ConnectionError):
        return Failure(f"connection error: {kind}: {short(error)}", retryable=True, kind="connection")
    if isinstance(error, ValueError) and kind in ("JSONDecodeError", "ValidationError"):
        # A body that is not the protocol's JSON (a gateway's HTML page, a garbled proxy reply):
        # often transient, so worth another attempt.
        return Failure(f"malformed response: {kind}: {short(error)}", retryable=True, kind="bad_response")
    # A response the SDK could not read, or anything else unexpected: report, do not retry.
    return Failure(f"unexpected {kind}: {short(error)}", retryable=False, kind="bad_response")
