"""Any OpenAI-compatible chat.completions server through the `openai` SDK.

The same client talks to OpenAI, Ollama (http://localhost:11434/v1), vLLM (:8000/v1),
LM Studio (:1234/v1) and Gemini's OpenAI-compatible endpoint. Images go as data-URI JPEGs.
The `openai` package is an optional extra (`pip install 'vlmnav-app[openai]'`) and is imported
only when this backend is built.
"""

from __future__ import annotations

import importlib
import re
from dataclasses import dataclass, field
from typing import Any, Literal

from ..errors import UserError
from .clients import key_digest, shared_client
from .images import EncodedImage
from .remote import (
    Answer,
    AnswerCounts,
    GenerationSettings,
    RemoteBackend,
    RemoteSettings,
    classify_transport_error,
    short,
)
from .retry import RETRYABLE_STATUS, Failure, parse_retry_after, status_kind

LOCAL_SERVER_KEY = "not-needed"  # local servers ignore the key, but the SDK insists on one


@dataclass(frozen=True)
class OpenAISettings(RemoteSettings):
    model: str = ""  # required: ids differ per server ("llava", "qwen2.5vl:7b", "gpt-4o-mini")
    # OpenAI's own API rejects top_k, so it is off here; vLLM users can set it (or extra_body).
    generation: GenerationSettings = field(default_factory=lambda: GenerationSettings(top_k=None))
    # New OpenAI models take max_completion_tokens; Ollama/vLLM/LM Studio take max_tokens.
    max_tokens_field: Literal["max_tokens", "max_completion_tokens"] = "max_tokens"
    image_detail: Literal["auto", "low", "high"] | None = None  # None: not sent
    extra_body: dict[str, Any] = field(default_factory=dict)  # server-specific options


def require_openai() -> Any:
    try:
        return importlib.import_module("openai")
    except ModuleNotFoundError:
        raise UserError(
            "the openai backend needs the openai package: pip install 'vlmnav-app[openai]'"
        ) from None


class OpenAIBackend(RemoteBackend):
    name = "openai"

    def __init__(self, settings: OpenAISettings, *, api_key: str | None = None):
        if not settings.model:
            raise ValueError("OpenAIBackend needs a model id")  # registry gives the user message
        super().__init__(settings, api_key)
        self._openai = require_openai()
        key = api_key or LOCAL_SERVER_KEY
        self._client = shared_client(
            ("openai", key_digest(key), settings.base_url, settings.timeout_s),
            lambda: self._openai.OpenAI(
                api_key=key,
                base_url=settings.base_url,
                timeout=settings.timeout_s,
                max_retries=0,  # our RetryPolicy is the one in force
            ),
        )

    def _messages(self, images: list[EncodedImage], prompt: str, system: str) -> list[dict]:
        settings: OpenAISettings = self.settings  # type: ignore[assignment]
        content: list[dict] = [{"type": "text", "text": prompt}]
        for image in images:
            image_url: dict[str, str] = {"url": image.data_uri()}
            if settings.image_detail:
                image_url["detail"] = settings.image_detail
            content.append({"type": "image_url", "image_url": image_url})
        messages = [{"role": "system", "content": system}] if system else []
        return messages + [{"role": "user", "content": content}]

    def _request(self, images: list[EncodedImage], prompt: str, system: str) -> Answer:
        settings: OpenAISettings = self.settings  # type: ignore[assignment]
        generation = settings.generation
        extra_body = dict(settings.extra_body)
        if generation.top_k is not None:
            extra_body.setdefault("top_k", generation.top_k)  # vLLM honours it; others ignore it
        response = self._client.chat.completions.create(
            model=self.model,
            messages=self._messages(images, prompt, system),
            temperature=generation.temperature,
            top_p=generation.top_p,
            extra_body=extra_body or None,
            **{settings.max_tokens_field: generation.max_output_tokens},
        )
        return _answer_from(response)

    def _classify(self, error: BaseException) -> Failure:
        openai = self._openai
        if isinstance(error, openai.APIStatusError):
            code = error.status_code
            retry_after = parse_retry_after(error.response.headers.get("retry-after"))
            message = re.sub(r"^Error code: \d+ - ", "", str(error.message))
            return Failure(f"HTTP {code}: {short(message)}", code in RETRYABLE_STATUS, retry_after, status_kind(code))
        if isinstance(error, openai.APITimeoutError):
            return Failure("timeout: the server did not answer in time", retryable=True, kind="timeout")
        if isinstance(error, openai.APIConnectionError):
            cause = error.__cause__ or error
            return Failure(
                f"connection error: {type(cause).__name__}: {short(cause)}", retryable=True, kind="connection"
            )
        return classify_transport_error(error)


def _answer_from(response: Any) -> Answer:
    usage = response.usage
    common = AnswerCounts(
        input_tokens=int(getattr(usage, "prompt_tokens", 0) or 0),
        output_tokens=int(getattr(usage, "completion_tokens", 0) or 0),
        model_version=response.model or "",
    )
    if not response.choices:
        return Answer("", finish_reason="no choices", **common)
    choice = response.choices[0]
    finish = choice.finish_reason or ""
    message = choice.message
    if getattr(message, "refusal", None):
        return Answer("", finish_reason=finish, blocked=f"refused: {short(message.refusal)}", **common)
    blocked = "finish reason content_filter" if finish == "content_filter" else None
    return Answer(message.content or "", finish_reason=finish, blocked=blocked, **common)
