"""OpenAIBackend with the real openai SDK against the loopback fake server."""

import json
import logging

import pytest

from vlmnav_app.vlm.images import JPEG_MAGIC, decode_jpeg
from vlmnav_app.vlm.openai_compat import LOCAL_SERVER_KEY, OpenAIBackend, OpenAISettings
from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import Reply

from .conftest import FAST_RETRY, SECRET


def backend_for(server, api_key=SECRET, **changes):
    changes.setdefault("model", "llava:13b")
    options = {"timeout_s": 5.0, "retry": FAST_RETRY, **changes}
    settings = OpenAISettings(base_url=server.openai_url, **options)
    return OpenAIBackend(settings, api_key=api_key)


def test_request_carries_model_prompt_system_and_data_uri_jpeg(server, image):
    server.script(Reply(text="I see a door. {'action': 3}", model_version="llava:13b"))
    response = backend_for(server).generate([image, image], "Which action?", system="You are a robot.")

    (request,) = server.requests
    assert request.path == "/v1/chat/completions"
    assert request.model == "llava:13b" and request.texts() == ["Which action?"]
    assert request.system() == "You are a robot."
    assert request.headers["authorization"] == f"Bearer {SECRET}"
    body = request.body
    assert (body["temperature"], body["top_p"], body["max_tokens"]) == (1.0, 0.8, 500)
    assert "top_k" not in body  # OpenAI's API rejects it; off by default
    images = request.images()
    assert len(images) == 2 and all(mime == "image/jpeg" and data.startswith(JPEG_MAGIC) for mime, data in images)
    assert decode_jpeg(images[0][1]).shape == (480, 640, 3)

    assert response.ok and response.text.endswith("{'action': 3}") and response.model == "llava:13b"
    assert (response.usage.input_tokens, response.usage.output_tokens) == (1200, 80)
    assert response.usage.cost_usd == 0.0  # a local model is free
    assert response.image_bytes == sum(len(data) for _, data in images)


def test_local_server_without_key_gets_a_placeholder(server, image):
    backend_for(server, api_key=None).generate([image], "q")
    assert server.requests[0].headers["authorization"] == f"Bearer {LOCAL_SERVER_KEY}"


def test_max_completion_tokens_field_for_new_openai_models(server, image):
    backend_for(server, max_tokens_field="max_completion_tokens").generate([image], "q")
    body = server.requests[0].body
    assert body["max_completion_tokens"] == 500 and "max_tokens" not in body


def test_429_and_500_are_retried_then_succeed(server, image):
    server.script(Reply(status=429, headers={"Retry-After": "0.2"}), Reply(status=500), Reply(text="{'action': 0}"))
    response = backend_for(server).generate([image], "q")
    assert response.ok and response.attempts == 3 and response.retry_delays_s[0] >= 0.2


def test_timeout_becomes_an_error(server, image):
    server.script(Reply(delay_s=2.0))
    response = backend_for(server, timeout_s=1.0, retry=RetryPolicy(max_attempts=1)).generate([image], "q")
    assert response.error.startswith("timeout") and response.text == ""


@pytest.mark.parametrize(
    "reply, expected",
    [
        (Reply(text=""), "empty answer (finish reason stop)"),
        (Reply(no_candidates=True), "empty answer (finish reason no choices)"),
        (Reply(refusal="I can't help with that."), "blocked: refused: I can't help with that."),
        (Reply(text="", finish_reason="content_filter"), "blocked: finish reason content_filter"),
        (Reply(status=401), "HTTP 401"),
    ],
)
def test_unusable_answers_become_errors(server, image, reply, expected):
    server.script(reply)
    response = backend_for(server).generate([image], "q")
    assert response.error.startswith(expected) and len(server.requests) == 1


def test_key_never_appears(server, image, caplog):
    caplog.set_level(logging.DEBUG)
    server.script(Reply(status=401, body={"error": {"message": f"Incorrect API key provided: {SECRET}"}}))
    backend = backend_for(server)
    response = backend.generate([image], "q")
    assert response.error.startswith("HTTP 401") and "***" in response.error
    for text in (response.error, json.dumps(response.to_json()), repr(backend), caplog.text):
        assert SECRET not in text


def test_model_is_required():
    with pytest.raises(ValueError):
        OpenAIBackend(OpenAISettings(base_url="http://127.0.0.1:1/v1"))
