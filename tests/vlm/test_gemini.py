"""GeminiBackend with the real google-genai SDK against the loopback fake server."""

import json
import logging

import pytest

from vlmnav_app.vlm.clients import WAYS
from vlmnav_app.vlm.gemini import DEFAULT_GEMINI_MODEL, GeminiBackend, GeminiSettings
from vlmnav_app.vlm.images import JPEG_MAGIC, JpegSettings, decode_jpeg
from vlmnav_app.vlm.remote import GenerationSettings
from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import FAKE_MODEL_VERSION, FakeVLMServer, Reply

from .conftest import FAST_RETRY, SECRET


def backend_for(server, **changes):
    options = {"timeout_s": 5.0, "retry": FAST_RETRY, **changes}
    settings = GeminiSettings(base_url=server.url, **options)
    return GeminiBackend(settings, api_key=SECRET)


def assert_no_secret(*things):
    for thing in things:
        assert SECRET not in (thing if isinstance(thing, str) else json.dumps(thing, default=str))


def test_request_carries_model_prompt_system_settings_and_jpeg(server, image):
    server.script(Reply(text="The hallway leads on. {'action': 2}"))
    backend = backend_for(server, jpeg=JpegSettings(max_side=320, quality=80))
    response = backend.generate([image], "Which action?", system="You are a robot.")

    (request,) = server.requests
    assert request.path.endswith(f"/models/{DEFAULT_GEMINI_MODEL}:generateContent")
    assert request.model == DEFAULT_GEMINI_MODEL
    assert request.texts() == ["Which action?"]
    assert request.system() == "You are a robot."
    assert request.headers["x-goog-api-key"] == SECRET  # sent as a header, not in the URL
    assert SECRET not in request.path
    config = request.body["generationConfig"]
    assert (config["temperature"], config["topP"], config["topK"], config["maxOutputTokens"]) == (1.0, 0.8, 40, 500)
    ((mime, data),) = request.images()
    assert mime == "image/jpeg" and data.startswith(JPEG_MAGIC)
    assert decode_jpeg(data).shape == (240, 320, 3)

    assert response.ok and response.text.endswith("{'action': 2}")
    assert response.model == FAKE_MODEL_VERSION  # what the server reports, not the alias
    assert response.usage.input_tokens == 1200 and response.usage.output_tokens == 80
    assert response.images[0].nbytes == len(data) and response.image_bytes == len(data)
    assert response.attempts == 1 and response.finish_reason == "STOP"


def test_alias_is_priced_when_the_reported_version_is_unknown(server, image):
    server.script(Reply(input_tokens=1_000_000, output_tokens=0, model_version="gemini-3.8-flash"))
    assert backend_for(server).generate([image], "q").usage.cost_usd == pytest.approx(0.50)
    server.script(Reply(input_tokens=1_000_000, output_tokens=0, model_version="unknown-build"))
    assert backend_for(server).generate([image], "q").usage.cost_usd == pytest.approx(0.50)  # by the alias


def test_generation_settings_are_settings(server, image):
    generation = GenerationSettings(temperature=0.2, top_p=0.5, top_k=None, max_output_tokens=64)
    backend_for(server, model="gemini-3.5-flash-lite", generation=generation).generate([image], "q")
    (request,) = server.requests
    assert request.model == "gemini-3.5-flash-lite"
    config = request.body["generationConfig"]
    assert config["temperature"] == 0.2 and config["maxOutputTokens"] == 64 and "topK" not in config


def test_429_with_retry_after_then_500_are_retried(server, image):
    server.script(Reply(status=429, headers={"Retry-After": "1"}), Reply(status=500), Reply(text="{'action': 1}"))
    response = backend_for(server).generate([image], "q")
    assert response.ok and response.text == "{'action': 1}"
    assert response.attempts == 3 and len(server.requests) == 3
    assert response.retry_delays_s[0] >= 1.0  # the server's Retry-After was honoured


def test_retry_info_in_the_body_is_honoured(server, image):
    body = {"error": {"code": 429, "status": "RESOURCE_EXHAUSTED", "message": "quota",
                      "details": [{"@type": "type.googleapis.com/google.rpc.RetryInfo", "retryDelay": "0.3s"}]}}
    server.script(Reply(status=429, body=body), Reply())
    response = backend_for(server).generate([image], "q")
    assert response.ok and response.retry_delays_s[0] >= 0.3


def test_sdk_retries_are_off_so_ours_count(server, image):
    server.script(*[Reply(status=503)] * 10)
    response = backend_for(server, retry=RetryPolicy(max_attempts=2, initial_delay_s=0.01)).generate([image], "q")
    assert not response.ok and response.attempts == 2 and len(server.requests) == 2
    assert "HTTP 503" in response.error and "gave up after 2 attempts" in response.error


def test_client_error_is_not_retried(server, image):
    server.script(Reply(status=400))
    response = backend_for(server).generate([image], "q")
    assert response.error.startswith("HTTP 400") and len(server.requests) == 1


def test_timeout_becomes_an_error(server, image):
    server.script(Reply(delay_s=2.0), Reply(delay_s=2.0))
    backend = backend_for(server, timeout_s=1.0, retry=RetryPolicy(max_attempts=2, initial_delay_s=0.01))
    response = backend.generate([image], "q")
    assert not response.ok and response.error.startswith("timeout") and response.attempts == 2
    assert response.text == ""


@pytest.mark.parametrize(
    "reply, expected",
    [
        (Reply(text=""), "empty answer"),
        (Reply(text="   "), "empty answer"),
        (Reply(no_candidates=True), "empty answer (finish reason no candidates)"),
        (Reply(text="", finish_reason="MAX_TOKENS"), "empty answer (finish reason MAX_TOKENS)"),
        (Reply(text="", finish_reason="SAFETY"), "blocked: finish reason SAFETY"),
        (Reply(text="partial", finish_reason="RECITATION"), "blocked: finish reason RECITATION"),
        (Reply(block_reason="PROHIBITED_CONTENT"), "blocked: prompt blocked (PROHIBITED_CONTENT)"),
    ],
)
def test_unusable_answers_become_errors_not_exceptions(server, image, reply, expected):
    server.script(reply)
    response = backend_for(server).generate([image], "q")
    assert response.error is not None and response.error.startswith(expected)
    assert len(server.requests) == 1  # a model's refusal is not retried


def test_connection_refused_is_an_error(image):
    settings = GeminiSettings(base_url="http://127.0.0.1:9", timeout_s=2.0, retry=RetryPolicy(max_attempts=2, initial_delay_s=0.01))
    response = GeminiBackend(settings, api_key=SECRET).generate([image], "q")
    assert response.error.startswith("connection error") and response.attempts == 2


def test_key_never_appears_in_errors_reprs_records_or_logs(server, image, caplog):
    caplog.set_level(logging.DEBUG)
    echo = {"error": {"code": 403, "status": "PERMISSION_DENIED", "message": f"API key {SECRET} not valid"}}
    server.script(Reply(status=403, body=echo), Reply(status=500), Reply(status=500), Reply(status=500), Reply(status=500))
    backend = backend_for(server)
    first = backend.generate([image], "q")
    second = backend.generate([image], "q")
    assert "API key *** not valid" in first.error and second.error
    assert_no_secret(first.error, second.error, first.to_json(), second.to_json(), repr(backend), str(backend.__dict__.get("settings")))
    assert_no_secret(caplog.text)


def test_gemini_needs_a_key():
    with pytest.raises(ValueError):
        GeminiBackend(GeminiSettings(), api_key="")


def test_answer_goes_through_the_methods_parser(server, image):
    from vlmnav_app.method.parsing import parse_action

    server.script(Reply(text="I see a corridor on the left.\n```json\n{\"action\": 4}\n```"))
    response = backend_for(server).generate([image], "q")
    parsed = parse_action(response.text, valid=(0, 1, 2, 3, 4))
    assert parsed.valid and parsed.value == 4


def test_backends_of_one_endpoint_share_the_sdk_clients_and_their_connections(server, image):
    # eval builds a backend per episode: later episodes reuse the clients of earlier ones and
    # their open connections (WAYS connections for all), where a client per backend reconnected
    # every episode.
    for _ in range(2 * WAYS):
        assert backend_for(server).generate([image], "q").ok
    assert len({request.peer for request in server.requests}) == WAYS
    # Another key or another timeout is another client.
    assert GeminiBackend(GeminiSettings(base_url=server.url, timeout_s=5.0, retry=FAST_RETRY),
                         api_key="another-key").generate([image], "q").ok
    assert backend_for(server, timeout_s=7.0).generate([image], "q").ok
    assert len({request.peer for request in server.requests}) == WAYS + 2


def test_the_connection_pool_does_not_queue_many_calls_in_flight(image):
    # 64 episodes in flight make 128 calls at once; the SDK's httpx default pool (100
    # connections) held 28 of them back inside the client. Every call must reach the server.
    from concurrent.futures import ThreadPoolExecutor
    import threading

    calls = 120
    arrived = threading.Barrier(calls, timeout=20)

    def all_at_once(request):
        try:
            arrived.wait()  # answers only once every call is at the server
        except threading.BrokenBarrierError:
            return Reply(status=500)
        return Reply()

    with FakeVLMServer(all_at_once) as many:
        backend = backend_for(many, retry=RetryPolicy(max_attempts=1), timeout_s=60.0)
        with ThreadPoolExecutor(calls) as pool:
            responses = list(pool.map(lambda _: backend.generate([image[:64, :64]], "q"), range(calls)))
    assert [r.error for r in responses if not r.ok] == []


def test_episodes_starting_at_once_build_one_client(server, image, monkeypatch):
    # The episodes of eval --concurrency start together: one per slot builds an SDK client
    # (loading the CA bundle), the others wait for it instead of each building their own.
    from concurrent.futures import ThreadPoolExecutor

    from google import genai

    built = []
    real = genai.Client

    def counting_client(*args, **kwargs):
        built.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(genai, "Client", counting_client)
    with ThreadPoolExecutor(16) as pool:
        backends = list(pool.map(lambda _: backend_for(server, timeout_s=11.0), range(16)))
    assert len(built) == WAYS and len({id(b._client) for b in backends}) == WAYS
    assert backends[5].generate([image], "q").ok


def test_the_sdk_clients_share_one_tls_context(server, image, monkeypatch):
    # Each client made its own SSL contexts (sync, async, websocket: 80-110 ms of CPU a client);
    # the process's clients now get the one the SDK makes, made once.
    import ssl

    from vlmnav_app.vlm import gemini
    from vlmnav_app.vlm.clients import forget_shared_clients

    made = []
    real = ssl.SSLContext.__new__

    def counting(cls, *args, **kwargs):
        made.append(1)
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(gemini, "_TLS", [])
    monkeypatch.setattr(ssl.SSLContext, "__new__", counting)
    forget_shared_clients()
    backends = [backend_for(server, timeout_s=13.0) for _ in range(WAYS)]
    assert len({id(b._client) for b in backends}) == WAYS
    assert len(made) == 1
    assert backends[3].generate([image], "q").ok
    forget_shared_clients()
