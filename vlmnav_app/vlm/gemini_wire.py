"""generateContent through the google-genai SDK's own HTTP client, without its per-call pydantic work.

`client.models.generate_content` validates the call into pydantic models and converts them back
to the REST JSON on every call: ~2 ms of CPU a call at 512x288 (3 against 1 ms, measured on the
loopback fake; docs/BENCHMARKS.md), most of it `get_value_by_path` walking the ~40 fields of
GenerateContentConfig, which is the same for every call of a backend. Here that conversion runs
once per system prompt, by the SDK's own functions, and gives a template; a call fills in only
its contents (the JPEG parts and the prompt, in the shape the SDK writes them) and sends the body
through the SDK's API client (`client._api_client.request`: its base URL, API version, headers,
key, timeout and error classes). The answer is read by the SDK's own response conversion, and a
continuation token is followed by the SDK's own loop, so the call returns what
`generate_content` returns. The bytes sent are the same as the SDK's
(tests/vlm/test_gemini_wire.py compares them at the fake server).

The SDK's internals are not its public API: `GeminiWire.build` returns None, and the backend
uses `generate_content`, when the installed SDK lacks any of the pieces used here, or when the
contents built here differ from the SDK's own for a probe call.
"""

from __future__ import annotations

import base64
import copy
import importlib
import json
import logging
from typing import Any, Sequence
from urllib.parse import urlencode

from .images import EncodedImage

log = logging.getLogger(__name__)

_PROBE_JPEG = b"\xff\xd8\xff\xe0probe"
_SHARED_TEMPLATES: dict[tuple, tuple[Any, "_Template"]] = {}  # key -> (the API client, its template)
_MAX_SHARED_TEMPLATES = 256


class GeminiWire:
    """One backend's fast path: templates by system prompt (see the module docstring)."""

    def __init__(self, client: Any, model: str, config_fields: dict[str, Any]):
        self._client = client
        self._api = client._api_client
        self._model = model
        self._config_fields = config_fields
        self._types = importlib.import_module("google.genai.types")
        self._models = importlib.import_module("google.genai.models")
        self._common = importlib.import_module("google.genai._common")
        self._extra = importlib.import_module("google.genai._extra_utils")
        self._templates: dict[str | None, _Template] = {}

    @classmethod
    def build(cls, client: Any, model: str, config_fields: dict[str, Any]) -> "GeminiWire | None":
        """The fast path, or None where the SDK does not offer what it uses (then the SDK's
        `generate_content` is used)."""
        try:
            wire = cls(client, model, config_fields)
            if getattr(wire._api, "vertexai", True) or not all(
                callable(getattr(module, name, None)) for module, name in (
                    (wire._api, "request"), (wire._api, "_verify_response"),
                    (wire._models, "_GenerateContentParameters_to_mldev"),
                    (wire._models, "_GenerateContentResponse_from_mldev"),
                    (wire._common, "convert_to_dict"), (wire._common, "encode_unserializable_types"),
                    (wire._extra, "should_continue_generation"), (wire._extra, "prepare_continuation_config"),
                    (wire._extra, "merge_continuation_responses"), (wire._types, "_GenerateContentParameters"),
                    (wire._client.models, "_generate_content"),
                    (wire._types.GenerateContentResponse, "_from_response"))):
                return None
            wire._template(None)  # the probe: contents as the SDK builds them, or no fast path
        except Exception as error:  # noqa: BLE001 - any surprise in the SDK: use its public call
            log.debug("google-genai fast path off: %s: %s", type(error).__name__, error)
            return None
        return wire

    # -- what the SDK's generate_content does, once ---------------------------------------
    def sdk_contents(self, images: Sequence[EncodedImage], prompt: str) -> list[Any]:
        """The contents as the backend hands them to `generate_content`."""
        types = self._types
        parts = [types.Part.from_bytes(data=image.data, mime_type="image/jpeg") for image in images]
        parts.append(types.Part.from_text(text=prompt))
        return [types.Content(role="user", parts=parts)]

    def sdk_config(self, system: str | None) -> Any:
        return self._types.GenerateContentConfig(system_instruction=system, **self._config_fields)

    def _template(self, system: str | None) -> "_Template":
        template = self._templates.get(system)
        if template is None:
            # The backends of an eval (one an episode) share a few SDK clients: their templates
            # are made once a client, model, configuration and system prompt.
            key = (id(self._api), self._model, repr(sorted(self._config_fields.items())), system)
            shared = _SHARED_TEMPLATES.get(key)
            if shared is None or shared[0] is not self._api:
                if len(_SHARED_TEMPLATES) >= _MAX_SHARED_TEMPLATES:
                    _SHARED_TEMPLATES.clear()
                shared = _SHARED_TEMPLATES[key] = (self._api, self._make_template(system))
            template = self._templates[system] = shared[1]
        return template

    def _make_template(self, system: str | None) -> "_Template":
        """models.py `_generate_content`'s request building (the Gemini API branch), on a probe."""
        config = self.sdk_config(system)
        probe = [EncodedImage(_PROBE_JPEG, 1, 1, "")]
        parameters = self._types._GenerateContentParameters(model=self._model, contents=self.sdk_contents(probe, "probe"),
                                                            config=config)
        request = self._models._GenerateContentParameters_to_mldev(self._api, parameters, None, parameters)
        url = request.get("_url")
        path = "{model}:generateContent".format_map(url) if url else "{model}:generateContent"
        query = request.get("_query")
        if query:
            path = f"{path}?{urlencode(query)}"
        request.pop("config", None)
        if getattr(parameters.config, "http_options", None) is not None:
            raise ValueError("per-call http_options")  # none are set; the SDK would pass them on
        request = self._common.encode_unserializable_types(self._common.convert_to_dict(request))
        body = {key: value for key, value in request.items() if not key.startswith("_")}
        if json.dumps(body.get("contents")) != json.dumps(_contents(probe, "probe")):
            raise ValueError("the SDK writes contents differently")
        response_config = {name: getattr(parameters.config, name, None)
                           for name in ("response_schema", "response_json_schema", "include_all_fields")}
        return _Template(path, body, parameters, config, response_config)

    # -- one call -------------------------------------------------------------------------
    def request_body(self, images: Sequence[EncodedImage], prompt: str, system: str | None) -> tuple[str, dict]:
        """The path and JSON body `generate_content` would send for this call."""
        template = self._template(system)
        contents = _contents(images, prompt)
        # a fresh dict for every call: the SDK's request building deletes and updates keys
        return template.path, {key: contents if key == "contents" else copy.deepcopy(value)
                               for key, value in template.body.items()}

    def generate(self, images: Sequence[EncodedImage], prompt: str, system: str | None) -> Any:
        """A GenerateContentResponse, as `generate_content` returns it."""
        template = self._template(system)
        path, body = self.request_body(images, prompt, system)
        http = self._api.request("post", path, body, None)
        response = self._response(http, template)
        token = self._extra.should_continue_generation(response)
        if not token:
            return response
        # A continuation: the SDK's own loop (`_generate_content_with_continuation`) from hop 2.
        contents, responses = self.sdk_contents(images, prompt), [response]
        while token:
            call_config = self._extra.prepare_continuation_config(template.config, token)
            responses.append(self._client.models._generate_content(model=self._model, contents=contents,
                                                                   config=call_config))
            token = self._extra.should_continue_generation(responses[-1])
        return self._extra.merge_continuation_responses(responses, config=template.config)

    def _response(self, http: Any, template: "_Template") -> Any:
        types = self._types
        response = {} if not http.body else json.loads(http.body)
        response = self._models._GenerateContentResponse_from_mldev(response, None, template.parameters)
        value = types.GenerateContentResponse._from_response(response=response,
                                                             kwargs={"config": dict(template.response_config)})
        value.sdk_http_response = types.HttpResponse(headers=http.headers)
        self._api._verify_response(value)
        return value


class _Template:
    __slots__ = ("path", "body", "parameters", "config", "response_config")

    def __init__(self, path: str, body: dict, parameters: Any, config: Any, response_config: dict):
        self.path, self.body, self.parameters, self.config = path, body, parameters, config
        self.response_config = response_config


def _contents(images: Sequence[EncodedImage], prompt: str) -> list[dict]:
    """The user turn as the SDK writes it: each JPEG as inline data (URL-safe base64, the
    SDK's encoding of bytes), then the prompt."""
    parts: list[dict] = [{"inlineData": {"data": base64.urlsafe_b64encode(image.data).decode("ascii"),
                                         "mime_type": "image/jpeg"}} for image in images]
    parts.append({"text": prompt})
    return [{"parts": parts, "role": "user"}]
