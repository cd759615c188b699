"""What one agent step leaves behind: a JSON-serialisable `StepRecord`.

It holds everything needed to audit or replay a step without the images themselves: the pose,
the candidates as offered, the exact prompt texts, each call's raw answer, usage, model version
and the hashes and sizes of the images as sent (from the backend's `VLMResponse.images`, i.e.
the encoded JPEG bytes; for offline policies, which send nothing, the hash of the raw RGB array),
the parse result, the fallback used, and what was finally executed and by whom.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from typing import Any, Sequence

import numpy as np

from vlmnav_app.jsonsafe import json_safe
from vlmnav_app.vlm.protocol import Usage, VLMResponse

from .parsing import MAX_CHARS

FALLBACK_NONE = "fallback:none"
# A record keeps at most the part of an answer the parser reads (its last MAX_CHARS): a server
# that sends megabytes must not fill the disk at a line per step, and re-parsing the kept text
# gives the same result.
MAX_RAW_TEXT_CHARS = MAX_CHARS


def kept_text(text: str) -> str:
    """`text`, or its last MAX_RAW_TEXT_CHARS characters after a note of how many were dropped."""
    if len(text) <= MAX_RAW_TEXT_CHARS:
        return text
    return f"[first {len(text) - MAX_RAW_TEXT_CHARS} characters not kept] " + text[-MAX_RAW_TEXT_CHARS:]


def array_digest(image: np.ndarray) -> dict:
    """sha256 and size of an RGB array's raw bytes (what a record keeps when no JPEG was sent)."""
    data = np.ascontiguousarray(image)
    return {
        "sha256": hashlib.sha256(data.tobytes()).hexdigest(),
        "nbytes": int(data.nbytes),
        "width": int(data.shape[1]),
        "height": int(data.shape[0]),
        "encoding": "raw-rgb",
    }


@dataclass
class CallRecord:
    """One model call: what was asked and what came back."""

    kind: str  # "action", "stop", "pivot"
    prompt: str
    system: str
    image_roles: list[str]
    images: list[dict]  # sha256, nbytes, width, height, encoding ("jpeg" or "raw-rgb")
    raw_text: str = ""
    parsed: dict = field(default_factory=dict)  # ParseResult.to_json()
    latency_s: float = 0.0
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0
    model: str = ""
    error: str | None = None
    error_kind: str | None = None  # vlm.protocol.ERROR_KINDS: timeout, rate_limited, blocked, ...
    attempts: int = 1
    finish_reason: str = ""
    iteration: int | None = None  # PIVOT's iteration, 0-based

    @staticmethod
    def from_response(
        kind: str,
        prompt: str,
        system: str,
        images: Sequence[np.ndarray],
        image_roles: Sequence[str],
        response: VLMResponse,
        iteration: int | None = None,
    ) -> "CallRecord":
        if response.images:
            sent = [dict(asdict(image), encoding="jpeg") for image in response.images]
        else:
            sent = [array_digest(image) for image in images]
        return CallRecord(
            kind=kind,
            prompt=prompt,
            system=system,
            image_roles=list(image_roles),
            images=sent,
            raw_text=kept_text(response.text or ""),
            latency_s=float(response.latency_s),
            input_tokens=int(response.usage.input_tokens),
            output_tokens=int(response.usage.output_tokens),
            cost_usd=float(response.usage.cost_usd),
            model=response.model or "",
            error=response.error,
            error_kind=response.error_kind or ("backend_crash" if response.error else None),
            attempts=int(response.attempts),
            finish_reason=getattr(response, "finish_reason", "") or "",
            iteration=iteration,
        )


@dataclass
class StepRecord:
    """One step of one agent. Built by `propose`, completed by `decide` and `commit`."""

    step: int
    method: str
    goal: dict  # kind, label (never the privileged instance id)
    pose: list[float]  # x, y, yaw
    phase: str  # "explore" or "confirm" (after a first stop yes; also the step a first yes redrew)
    candidates: list[dict]
    valid_actions: list[int]
    navigability: dict = field(default_factory=dict)  # mode, usable directions, r summary
    timings_ms: dict = field(default_factory=dict)
    calls: list[CallRecord] = field(default_factory=list)
    action: int | None = None  # the number decided (parsed, or the fallback's)
    action_valid: bool = False
    action_reason: str = ""
    fallback: str = FALLBACK_NONE
    stop_answer: bool | None = None
    stop_valid: bool = False
    stop_reason: str = ""
    consecutive_yes: int = 0
    stop: bool = False  # the decision ends the episode
    executed: dict | None = None  # number, chooser, theta, r, stop
    model: str = ""  # the model version(s) reported this step
    latency_s: float = 0.0  # wall time of decide (calls run concurrently)
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0
    errors: list[str] = field(default_factory=list)
    details: dict = field(default_factory=dict)  # method-specific (e.g. PIVOT's iterations)

    @property
    def usage(self) -> Usage:
        """This step's tokens and cost, summed over its calls."""
        return Usage(self.input_tokens, self.output_tokens, self.cost_usd)

    def add_call(self, call: CallRecord) -> None:
        self.calls.append(call)
        self.input_tokens += call.input_tokens
        self.output_tokens += call.output_tokens
        self.cost_usd += call.cost_usd
        if call.model and call.model not in self.model.split(", "):
            self.model = f"{self.model}, {call.model}" if self.model else call.model
        if call.error:
            self.errors.append(f"{call.kind}: {call.error}")

    def to_dict(self) -> dict[str, Any]:
        return json_safe(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)

    @staticmethod
    def from_dict(data: dict[str, Any]) -> "StepRecord":
        data = dict(data)
        data["calls"] = [CallRecord(**call) for call in data.get("calls", [])]
        return StepRecord(**data)
