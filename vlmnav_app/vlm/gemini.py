"""Gemini through the maintained `google-genai` SDK (`from google import genai`).

Not `google-generativeai`: that package reached end of support on 2025-11-30, warns on import
and re-encodes in-memory images as lossless WebP. Here images go as inline JPEG bytes.

The model id is a setting; the default is the alias `gemini-flash-latest`, which follows the
newest Flash model, and every response's reported `modelVersion` is kept in `VLMResponse.model`
so results stay attributable after the alias moves.
"""

from __future__ import annotations

import importlib
import ssl
import threading
from dataclasses import dataclass, field
from typing import Any

from .clients import key_digest, shared_client
from .gemini_wire import GeminiWire
from .images import EncodedImage
from .remote import Answer, AnswerCounts, RemoteBackend, RemoteSettings, classify_transport_error, short
from .retry import RETRYABLE_STATUS, Failure, parse_retry_after, status_kind

DEFAULT_GEMINI_MODEL = "gemini-flash-latest"

# Finish reasons after which the text (if any) is not the model's own complete answer.
_BLOCKING_FINISH = {
    "SAFETY", "RECITATION", "BLOCKLIST", "PROHIBITED_CONTENT", "SPII", "LANGUAGE", "OTHER",
    "IMAGE_SAFETY", "IMAGE_PROHIBITED_CONTENT", "IMAGE_OTHER", "IMAGE_RECITATION",
    "MALFORMED_FUNCTION_CALL", "UNEXPECTED_TOOL_CALL",
}


@dataclass(frozen=True)
class GeminiSettings(RemoteSettings):
    model: str = DEFAULT_GEMINI_MODEL
    api_version: str | None = None  # None: the SDK's default (v1beta)
    # Thinking models count thoughts against max_output_tokens; set one of these to bound them
    # (thinking_budget for 2.5-era models, thinking_level for 3-era ones). None: model default.
    thinking_budget: int | None = None
    thinking_level: str | None = None
    extra_headers: dict[str, str] = field(default_factory=dict)  # e.g. for a gateway


class GeminiBackend(RemoteBackend):
    name = "gemini"

    def __init__(self, settings: GeminiSettings = GeminiSettings(), *, api_key: str):
        if not api_key:
            raise ValueError("GeminiBackend needs an api_key")  # registry gives the user message
        super().__init__(settings, api_key)
        self._genai = importlib.import_module("google.genai")
        self._types = importlib.import_module("google.genai.types")
        # api_key always explicit: without one the auth library may probe a metadata server.
        self._client = shared_client(_client_key(settings, api_key), lambda: self._new_client(settings, api_key))
        self._config = self._generation_config(settings)
        # generate_content's request, converted once per system prompt (gemini_wire.py); None:
        # the SDK's generate_content for every call
        self._wire = GeminiWire.build(self._client, self.model, self._config)

    def _new_client(self, settings: GeminiSettings, api_key: str) -> Any:
        types = self._types
        options = dict(
            base_url=settings.base_url,
            api_version=settings.api_version,
            timeout=max(1, int(settings.timeout_s * 1000)),  # milliseconds
            headers=dict(settings.extra_headers) or None,
            # One attempt per SDK call: our RetryPolicy is the one in force.
            retry_options=types.HttpRetryOptions(attempts=1),
        )
        pool = _unbounded_pool()
        if pool is not None and "client_args" in types.HttpOptions.model_fields:
            options["client_args"] = pool
            tls = _shared_tls_context()
            if tls is not None and "async_client_args" in types.HttpOptions.model_fields:
                # the context the SDK would build for itself, built once for all clients
                options["client_args"] = {**pool, "verify": tls}
                options["async_client_args"] = {"verify": tls, "ssl": tls}
        return self._genai.Client(api_key=api_key, http_options=types.HttpOptions(**options))

    def _generation_config(self, settings: GeminiSettings) -> Any:
        types = self._types
        generation = settings.generation
        thinking = None
        if settings.thinking_budget is not None or settings.thinking_level is not None:
            thinking = types.ThinkingConfig(
                thinking_budget=settings.thinking_budget, thinking_level=settings.thinking_level
            )
        return dict(
            temperature=generation.temperature,
            top_p=generation.top_p,
            top_k=generation.top_k,
            max_output_tokens=generation.max_output_tokens,
            thinking_config=thinking,
        )

    def _request(self, images: list[EncodedImage], prompt: str, system: str) -> Answer:
        if self._wire is not None:
            return _answer_from(self._wire.generate(images, prompt, system or None))
        return _answer_from(self._sdk_generate(images, prompt, system or None))

    def _sdk_generate(self, images: list[EncodedImage], prompt: str, system: str | None) -> Any:
        """The SDK's public call (what the fast path sends the same bytes as)."""
        types = self._types
        parts = [types.Part.from_bytes(data=image.data, mime_type="image/jpeg") for image in images]
        parts.append(types.Part.from_text(text=prompt))
        config = types.GenerateContentConfig(system_instruction=system, **self._config)
        return self._client.models.generate_content(
            model=self.model, contents=[types.Content(role="user", parts=parts)], config=config
        )

    def _classify(self, error: BaseException) -> Failure:
        errors = importlib.import_module("google.genai.errors")
        if isinstance(error, errors.APIError):
            code = int(getattr(error, "code", 0) or 0)
            message = f"HTTP {code} {error.status or ''}: {short(error.message or '')}".strip()
            return Failure(message, code in RETRYABLE_STATUS, _retry_after(error), status_kind(code))
        return classify_transport_error(error)


def _client_key(settings: GeminiSettings, api_key: str) -> tuple:
    """Everything the client is built from (the key as a digest)."""
    return ("gemini", key_digest(api_key), settings.base_url, settings.api_version, settings.timeout_s,
            tuple(sorted(settings.extra_headers.items())))


_TLS: list[Any] = []  # the process's one SSL context for the SDK clients, once made
_TLS_LOCK = threading.Lock()


def _shared_tls_context() -> Any:
    """The SSL context a google-genai client makes for its HTTP clients (the SDK's own function,
    from the same environment: SSL_CERT_FILE / SSL_CERT_DIR, else the system's trust store),
    made once and handed to every client: each client made its own for its sync, async and
    websocket connections, 80-110 ms of CPU a client (8 clients a process, `clients.py`),
    against ~1 ms with the context given. None where the SDK offers no such function (each
    client then makes its own, as before)."""
    with _TLS_LOCK:
        if not _TLS:
            context = None
            try:
                api_client = importlib.import_module("google.genai._api_client")
                types = importlib.import_module("google.genai.types")
                args, _ = api_client.BaseApiClient._ensure_httpx_ssl_ctx(types.HttpOptions())
                context = args.get("verify")
            except Exception:  # noqa: BLE001 - an SDK without it: its clients make their own
                context = None
            _TLS.append(context if isinstance(context, ssl.SSLContext) else None)
        return _TLS[0]


def _unbounded_pool() -> dict[str, Any] | None:
    """Connection-pool limits for the SDK's httpx client: as many connections as there are
    requests in flight, all kept alive. The httpx default (100 connections, 20 kept) queues calls
    past the 100th inside the SDK and closes all but 20 connections after each burst of answers;
    how many run at once is the limiter's business (`--vlm-max-concurrent`), not the pool's."""
    for module in ("httpx2", "httpx"):  # whichever the SDK uses (it reads the Limits' type)
        try:
            limits = importlib.import_module(module).Limits
        except (ModuleNotFoundError, AttributeError):
            continue
        return {"limits": limits(max_connections=None, max_keepalive_connections=None)}
    return None


def _answer_from(response: Any) -> Answer:
    usage = response.usage_metadata
    input_tokens = int(getattr(usage, "prompt_token_count", 0) or 0) if usage else 0
    # Thinking tokens are billed as output.
    output_tokens = 0
    if usage:
        output_tokens = int(usage.candidates_token_count or 0) + int(usage.thoughts_token_count or 0)
    common = AnswerCounts(
        input_tokens=input_tokens,
        output_tokens=output_tokens,
        model_version=response.model_version or "",
    )
    feedback = response.prompt_feedback
    if feedback is not None and feedback.block_reason:
        return Answer("", blocked=f"prompt blocked ({_enum_name(feedback.block_reason)})", **common)
    if not response.candidates:
        return Answer("", finish_reason="no candidates", **common)
    candidate = response.candidates[0]
    finish = _enum_name(candidate.finish_reason) if candidate.finish_reason else ""
    parts = candidate.content.parts if candidate.content and candidate.content.parts else []
    # Thought summaries are not the answer; only the visible text is parsed.
    text = "".join(part.text for part in parts if part.text and not part.thought)
    blocked = f"finish reason {finish}" if finish in _BLOCKING_FINISH else None
    return Answer(text, finish_reason=finish, blocked=blocked, **common)


def _enum_name(value: Any) -> str:
    return str(getattr(value, "value", value))


def _retry_after(error: Any) -> float | None:
    """Retry-After header, else the RetryInfo `retryDelay` ("30s") Google puts in 429 bodies."""
    response = getattr(error, "response", None)
    headers = getattr(response, "headers", None)
    if headers is not None:
        seconds = parse_retry_after(headers.get("retry-after"))
        if seconds is not None:
            return seconds
    details = error.details if isinstance(getattr(error, "details", None), dict) else {}
    body = details.get("error", details)
    for item in body.get("details", []) if isinstance(body, dict) else []:
        delay = item.get("retryDelay") if isinstance(item, dict) else None
        if isinstance(delay, str) and delay.endswith("s"):
            return parse_retry_after(delay[:-1])
    return None
