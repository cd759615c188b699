"""The Gemini fast path (vlm/gemini_wire.py) sends the bytes the SDK's generate_content sends and
reads its answers as the SDK does, against the loopback fake server."""

import importlib

import numpy as np
import pytest

from vlmnav_app.vlm import gemini_wire
from vlmnav_app.vlm.clients import WAYS
from vlmnav_app.vlm.gemini import GeminiBackend, GeminiSettings, _answer_from
from vlmnav_app.vlm.images import encode_jpeg
from vlmnav_app.vlm.remote import GenerationSettings
from vlmnav_app.testing.fake_vlm import Reply

from .conftest import FAST_RETRY, SECRET

SETTINGS = {
    "default": {},
    "thinking budget": {"thinking_budget": 128},
    "thinking level": {"thinking_level": "low"},
    "no top_k, other sampling": {"generation": GenerationSettings(temperature=0.3, top_p=0.5, top_k=None,
                                                                  max_output_tokens=77)},
    "api version and headers": {"api_version": "v1beta", "extra_headers": {"x-gateway": "g1"}},
}
CALLS = [  # (images, prompt, system)
    (1, "Which action? Valid actions: 0, 1, 2", "You are a robot."),
    (1, "Is the goal close? {'done': 0 or 1}", ""),
    (0, "", ""),
    (2, "é ✓ \"quoted\"\n\ttabs \\ backslash \u2028", "système\n"),
]


def backend_for(server, **changes):
    settings = GeminiSettings(**{"base_url": server.url, "timeout_s": 5.0, "retry": FAST_RETRY, **changes})
    return GeminiBackend(settings, api_key=SECRET)


def encoded(count, image):
    return [encode_jpeg(np.roll(image, 7 * k, axis=1)) for k in range(count)]


@pytest.mark.parametrize("changes", SETTINGS.values(), ids=SETTINGS.keys())
def test_the_fast_path_sends_the_sdks_bytes(server, image, changes):
    backend = backend_for(server, **changes)
    assert backend._wire is not None  # else this test would compare the SDK with itself
    for count, prompt, system in CALLS:
        images = encoded(count, image)
        backend._request(images, prompt, system)
        backend._sdk_generate(images, prompt, system or None)
    assert len(server.requests) == 2 * len(CALLS)
    for fast, sdk in zip(server.requests[::2], server.requests[1::2]):
        assert fast.path == sdk.path
        assert fast.headers == sdk.headers
        assert fast.raw == sdk.raw and len(fast.raw) > 100


ANSWERS = {
    "text": Reply(text="Going on. {'action': 1}"),
    "safety": Reply(text="", finish_reason="SAFETY"),
    "prompt blocked": Reply(block_reason="PROHIBITED_CONTENT"),
    "no candidates": Reply(no_candidates=True),
    "an unknown finish reason": Reply(text="{'action': 0}", finish_reason="SOMETHING_NEW"),
    "thoughts and text": Reply(body={
        "candidates": [{"content": {"role": "model", "parts": [{"text": "hmm", "thought": True}, {"text": "{'done': 1}"}]},
                        "finishReason": "STOP"}],
        "usageMetadata": {"promptTokenCount": 10, "candidatesTokenCount": 3, "thoughtsTokenCount": 40},
        "modelVersion": "gemini-x"}),
}


@pytest.mark.parametrize("reply", ANSWERS.values(), ids=ANSWERS.keys())
def test_the_fast_path_reads_answers_as_the_sdk(server, image, reply):
    backend = backend_for(server)
    server.script(reply, reply)
    images = encoded(1, image)
    assert backend._request(images, "q", "s") == _answer_from(backend._sdk_generate(images, "q", "s"))


def test_a_continuation_is_followed_by_the_sdks_own_loop(server, image):
    first = Reply(body={"candidates": [{"content": {"role": "model", "parts": [{"text": "{'act"}]},
                                        "finishReason": "CONTINUATION", "continuationToken": "dG9rZW4="}],
                        "usageMetadata": {"promptTokenCount": 5, "candidatesTokenCount": 2}, "modelVersion": "m"})
    last = Reply(text="ion': 2}", input_tokens=5, output_tokens=3, model_version="m")
    backend = backend_for(server)
    images = encoded(1, image)
    server.script(first, last)
    fast = backend._request(images, "q", "s")
    server.script(first, last)
    sdk = _answer_from(backend._sdk_generate(images, "q", "s"))
    assert fast == sdk
    assert len(server.requests) == 4
    assert [r.raw for r in server.requests[:2]] == [r.raw for r in server.requests[2:]]
    assert server.requests[0].raw != server.requests[1].raw  # the second hop carries the token


def test_non_json_answers_are_the_same_error(server, image):
    server.script(Reply(raw=b"<html>502</html>"), Reply(raw=b"<html>502</html>"))
    images = encoded(1, image)
    backend = backend_for(server)
    errors = []
    for call in (lambda: backend._request(images, "q", ""), lambda: backend._sdk_generate(images, "q", None)):
        with pytest.raises(ValueError) as caught:
            call()
        errors.append((type(caught.value), backend._classify(caught.value)))
    assert errors[0] == errors[1]


def test_without_the_sdk_pieces_there_is_no_fast_path(server, monkeypatch):
    backend = backend_for(server)
    monkeypatch.delattr(importlib.import_module("google.genai._extra_utils"), "should_continue_generation")
    assert gemini_wire.GeminiWire.build(backend._client, backend.model, backend._config) is None


def test_where_the_sdk_writes_contents_otherwise_the_public_call_is_used(server, image, monkeypatch):
    monkeypatch.setattr(gemini_wire, "_contents", lambda images, prompt: [{"parts": [], "role": "user"}])
    backend = backend_for(server)
    assert backend._wire is None
    server.script(Reply(text="{'action': 2}"))
    assert backend.generate([image], "q").text == "{'action': 2}"
    assert len(server.requests[0].images()) == 1


def test_backends_of_one_client_share_its_templates(server, image, monkeypatch):
    made = []
    real = gemini_wire.GeminiWire._make_template
    monkeypatch.setattr(gemini_wire.GeminiWire, "_make_template",
                        lambda self, system: made.append(system) or real(self, system))
    backends = [backend_for(server, timeout_s=17.0) for _ in range(3 * WAYS)]  # a client in WAYS slots, in turn
    for backend in backends:
        backend._request(encoded(1, image), "q", "s")
    assert made.count(None) == made.count("s") == WAYS and len(made) == 2 * WAYS  # once a client and system prompt
    assert server.requests[0].raw == server.requests[-1].raw
