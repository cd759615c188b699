"""A canary API key in the environment of real `vlmnav-app episode` and `eval` runs against the
fake server, including failing calls whose error bodies echo the key back: the canary must never
appear in stdout, stderr or any file written under --out.

The runs are meaningful only if the key was really sent and the echo really came back, so each
test also checks that the server saw the canary and that the records hold the failure."""

from __future__ import annotations

import json
import socket
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply, is_stop_question

from tests.conftest import run_cli

from .conftest import CANARY, CANARY_TAIL, SMALL_HEIGHT, SMALL_WIDTH, assert_one_line_error, clean_env, first_valid_action, ScriptedVLM


def echo_key(status: int):
    """An error reply that quotes the credentials it was sent, as some gateways do."""

    def reply(request) -> Reply:
        sent = request.headers.get("x-goog-api-key") or request.headers.get("authorization", "")
        message = f"API key not valid: {sent!r}. Please pass a valid API key (got {CANARY})"
        body = {"error": {"code": status, "message": message, "status": "UNAUTHENTICATED", "type": "invalid_request_error",
                          "details": [{"reason": "API_KEY_INVALID", "metadata": {"key": sent, "header": f"Bearer {CANARY}"}}]}}
        return Reply(status=status, body=body)

    return reply


def echo_in_answer(request) -> Reply:
    """A 200 whose answer text quotes the key (a proxy echoing its request, a chatty model)."""
    if is_stop_question(request):
        return Reply(text=f"key={CANARY} {{'done': 0}}")
    return Reply(text=f"Authorization: Bearer {CANARY}\nI go on. {{'action': {first_valid_action(request)}}}")


def leaks(process, out: Path) -> list[str]:
    """Where the canary (or its tail, in case only a prefix was masked) shows up."""
    found = [name for name, text in (("stdout", process.stdout), ("stderr", process.stderr)) if CANARY_TAIL in text]
    if out.exists():
        found += [str(f) for f in out.rglob("*") if f.is_file() and CANARY_TAIL.encode() in f.read_bytes()]
    return found


def episode_args(vlm: str, base_url: str, out: Path, *extra: str) -> list[str]:
    model = ["--model", "fake-vl"] if vlm == "openai" else []
    return ["episode", "--scene", "compact_flat", "--goal", "plant", "--vlm", vlm, *model, "--base-url", base_url,
            "--max-steps", "2", "--no-images", "--out", str(out), *extra]


def eval_args(base_url: str, out: Path) -> list[str]:
    return ["eval", "--method", "vlmnav", "--vlm", "gemini", "--model", "fake-model", "--base-url", base_url,
            "--episodes", "1", "--scenes", "compact_flat", "--max-steps", "2", "--width", str(SMALL_WIDTH),
            "--height", str(SMALL_HEIGHT), "--quiet", "--out", str(out)]


# One run per command. Step 0: the action call gets a 401 and the stop call a 403, both echoing
# the key; step 1: both answers quote the key in their text.
STEP_KINDS = [("auth", "auth"), (None, None)]
RUNS = {
    "episode-gemini": lambda s, out: episode_args("gemini", s.url, out),
    "episode-openai": lambda s, out: episode_args("openai", s.openai_url, out),
    "eval-gemini": lambda s, out: eval_args(s.url, out),
}


def scripted():
    return ScriptedVLM(action_replies=[echo_key(401), echo_in_answer], stop_replies=[echo_key(403), echo_in_answer])


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every CLI run of this module, in parallel: the RUNS against the fake server, and one
    against a closed port ("refused")."""
    root = tmp_path_factory.mktemp("secrets")
    env = clean_env(GEMINI_API_KEY=CANARY, OPENAI_API_KEY=CANARY)

    def run(name):
        out = root / name
        if name == "refused":
            with socket.socket() as sock:
                sock.bind(("127.0.0.1", 0))
                url = f"http://127.0.0.1:{sock.getsockname()[1]}"
            args = episode_args("gemini", url, out, "--retries", "0", "--timeout", "2")
            return name, (run_cli(*args, env=env), out, None)
        with FakeVLMServer(scripted()) as server:
            process = run_cli(*RUNS[name](server, out), env=env)
            seen = [value for request in server.requests for value in request.headers.values() if CANARY in value]
        return name, (process, out, seen)

    with ThreadPoolExecutor(max_workers=4) as pool:
        return dict(pool.map(run, [*RUNS, "refused"]))


def _steps(out: Path) -> list[dict]:
    lines = [json.loads(line) for line in (out / "steps.jsonl").read_text().splitlines()]
    return [line for line in lines if line.get("type", "step") == "step"]


@pytest.mark.parametrize("name", RUNS)
def test_the_canary_key_never_appears(runs, name):
    process, out, seen = runs[name]
    assert process.returncode == 0, process.stderr[-3000:]
    assert seen, "the server never received the key: the test would prove nothing"
    assert leaks(process, out) == []
    steps = _steps(out)
    assert len(steps) == len(STEP_KINDS)
    for step, kinds in zip(steps, STEP_KINDS):
        calls = step["record"]["calls"]
        assert tuple(call["error_kind"] for call in calls) == kinds, calls
        for call in calls:
            if call["error_kind"]:
                assert "***" in call["error"]
            else:  # the answer that quoted the key is kept, masked, and still parsed
                assert "***" in call["raw_text"] and call["parsed"]["valid"], call


def test_connection_refused_with_the_canary_set(runs):
    process, out, _ = runs["refused"]
    assert process.returncode == 0, process.stderr[-3000:]
    assert leaks(process, out) == []
    for step in _steps(out):
        assert [call["error_kind"] for call in step["record"]["calls"]] == ["connection", "connection"]


def test_a_key_with_a_line_break_is_refused_without_showing_it(tmp_path):
    """httpx quotes an illegal header value in its error: such a key must not get that far."""
    broken = CANARY[:12] + "\n" + CANARY[12:]
    process = run_cli(*episode_args("gemini", "http://127.0.0.1:9", tmp_path / "run"), env=clean_env(GEMINI_API_KEY=broken))
    assert_one_line_error(process, "GEMINI_API_KEY")
    for piece in (CANARY[:12], CANARY[12:]):
        assert piece not in process.stdout + process.stderr
