"""Broken bodies and dropped connections, for both SDKs: errors or retries, never exceptions."""

import pytest

from vlmnav_app.vlm.gemini import GeminiBackend, GeminiSettings
from vlmnav_app.vlm.openai_compat import OpenAIBackend, OpenAISettings
from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import Reply

RETRY = RetryPolicy(max_attempts=2, initial_delay_s=0.01)
DROPPED = Reply(raw=b'{"candidates": [', content_length=500)


def make(kind, server):
    if kind == "gemini":
        return GeminiBackend(GeminiSettings(base_url=server.url, timeout_s=2.0, retry=RETRY), api_key="test-key-123456")
    return OpenAIBackend(OpenAISettings(model="llava", base_url=server.openai_url, timeout_s=2.0, retry=RETRY))


@pytest.mark.parametrize("kind", ["gemini", "openai"])
def test_non_json_body_is_retried_then_reported(server, image, kind):
    server.script(Reply(raw=b"<html>502 Bad Gateway</html>"), Reply(raw=b"<html>502 Bad Gateway</html>"))
    response = make(kind, server).generate([image], "q")
    assert response.error.startswith("malformed response") and response.attempts == 2


@pytest.mark.parametrize("kind", ["gemini", "openai"])
def test_connection_dropped_mid_body_is_retried(server, image, kind):
    server.script(DROPPED, Reply(text="{'action': 2}"))
    response = make(kind, server).generate([image], "q")
    assert response.ok and response.text == "{'action': 2}" and response.attempts == 2


@pytest.mark.parametrize("kind", ["gemini", "openai"])
def test_connection_dropped_every_time_is_an_error(server, image, kind):
    server.script(DROPPED, DROPPED)
    response = make(kind, server).generate([image], "q")
    assert response.error.startswith("connection error: RemoteProtocolError") and "gave up after 2" in response.error


@pytest.mark.parametrize("kind", ["gemini", "openai"])
def test_a_lone_surrogate_in_an_answer_arrives_as_a_replacement_character(server, image, kind):
    """A JSON answer may escape a lone surrogate ("\\ud800"); the SDK hands it on as a str UTF-8
    cannot encode, which broke every writer and viser's sender downstream."""
    server.script(Reply(text="{'action': 2} \ud800 done"))
    response = make(kind, server).generate([image], "q")
    assert response.ok and response.text == "{'action': 2} \ufffd done"
    response.text.encode("utf-8")  # raised UnicodeEncodeError before
