"""The one protocol every VLM backend and offline policy speaks: images + text in, text + usage out.

Offline policies (oracle, random) answer in the same text format a VLM uses, so their answers go
through the same parser as a real model's. The oracle is privileged: it reads `CallContext`
(ground truth the agent attaches to each call), which real VLM backends ignore.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Literal, Protocol, Sequence, runtime_checkable

import numpy as np

CallKind = Literal["action", "stop", "pivot"]

# What went wrong with a failed call (`VLMResponse.error_kind`), one word per fault so that records
# and evaluations can count them:
ERROR_KINDS = (
    "timeout",  # no answer within the per-attempt timeout
    "connection",  # could not connect, or the connection dropped mid-answer
    "rate_limited",  # HTTP 429 (retries spent, or a Retry-After longer than allowed)
    "server_error",  # HTTP 5xx
    "auth",  # HTTP 401 / 403: a bad or missing key
    "http_error",  # any other HTTP error status (400, 404, ...)
    "bad_response",  # a response that could not be read (truncated or non-JSON body)
    "blocked",  # the provider withheld or refused the answer (safety, recitation, refusal)
    "empty",  # a response without answer text
    "backend_crash",  # the backend raised (a bug; recorded, the episode goes on)
)


@dataclass(frozen=True)
class Usage:
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0


@dataclass(frozen=True)
class SentImage:
    """What a record keeps about one image sent to a model: the exact JPEG's hash and size."""

    sha256: str
    nbytes: int
    width: int
    height: int


@dataclass(frozen=True)
class VLMResponse:
    """What a backend returns. `error` is set (and `text` may be empty) when the call failed:
    timeout, HTTP error after retries, blocked/refused candidate, empty answer. A backend never
    raises for these; the agent records them as invalid steps."""

    text: str
    usage: Usage = field(default_factory=Usage)
    latency_s: float = 0.0
    model: str = ""  # the model version the server reports, when it reports one
    error: str | None = None  # short kind + message, never containing an API key
    error_kind: str | None = None  # one of ERROR_KINDS when `error` is set
    attempts: int = 1
    images: tuple[SentImage, ...] = ()  # the images as sent (empty for offline policies)
    finish_reason: str = ""  # as the server reports it (STOP, MAX_TOKENS, SAFETY, stop, ...)
    retry_delays_s: tuple[float, ...] = ()  # waits slept between attempts

    @property
    def ok(self) -> bool:
        return self.error is None

    @property
    def image_bytes(self) -> int:
        return sum(image.nbytes for image in self.images)

    def to_json(self) -> dict:
        """A JSON-serialisable dict (for step records)."""
        data = asdict(self)
        data["images"] = [asdict(image) for image in self.images]
        data["retry_delays_s"] = list(self.retry_delays_s)
        return data


@dataclass(frozen=True)
class CallContext:
    """Privileged facts about one call, for offline policies only (never sent to a VLM).

    kind: which question is asked. valid_actions: the numbers the prompt allows.
    endpoints: action number -> world (x, y) where that action would end (None for turn-around).
    turns: action number -> rotation in place (radians, + = left) of actions that only turn.
    For "pivot" calls, labels are the sample numbers and `pick` how many labels to return.
    """

    kind: CallKind
    valid_actions: tuple[int, ...] = ()
    endpoints: dict[int, tuple[float, float] | None] = field(default_factory=dict)
    pose: tuple[float, float, float] | None = None
    pick: int = 1
    turns: dict[int, float] = field(default_factory=dict)


@runtime_checkable
class VLMBackend(Protocol):
    name: str  # "gemini", "openai", "oracle", "random"
    model: str  # configured model id ("" for offline policies)
    privileged: bool  # True for policies that read ground truth (the oracle)

    def generate(
        self,
        images: Sequence[np.ndarray],
        prompt: str,
        *,
        system: str = "",
        context: CallContext | None = None,
    ) -> VLMResponse:
        """Ask one question about `images` (RGB uint8 arrays). Never raises on model faults."""
        ...
