"""VLM faults end to end: the real SDKs (google-genai, openai) against the loopback fake server,
driven by the real agent in a real NavEnv episode (runner), and by the evaluation.

Each step of one episode meets one fault on its action call. The episode must run to its step
limit without an exception; each step's record must name the fault (CallRecord.error_kind for a
failed call, parsed.kind for an unusable answer) and take a named fallback; the episode and the
evaluation summary must count them."""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from typing import Any, Callable

import pytest

from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation.store import read_lines
from vlmnav_app.method import make_agent
from vlmnav_app.method.parsing import CALL_FAILED, NO_ANSWER, OUT_OF_RANGE
from vlmnav_app.method.records import MAX_RAW_TEXT_CHARS
from vlmnav_app.method.settings import MethodSettings
from vlmnav_app.runner import run_episode
from vlmnav_app.runner.records import read_steps
from vlmnav_app.scenes.goals import located_goal
from vlmnav_app.vlm.gemini import GeminiBackend, GeminiSettings
from vlmnav_app.vlm.openai_compat import OpenAIBackend, OpenAISettings
from vlmnav_app.vlm.protocol import ERROR_KINDS
from vlmnav_app.testing.fake_vlm import Reply

from tests.conftest import RaisingBackend

from .conftest import CANARY, CANARY_TAIL, FAST_RETRY, SMALL_HEIGHT, SMALL_WIDTH, TIMEOUT_S, ScriptedVLM, first_valid_action, good_action

TRUNCATED_BODY = b'{"candidates": [{"content": {"parts": [{"te'
DROPPED = Reply(raw=b'{"candidates": [', content_length=500)  # the connection closes mid-body
HTML_502 = Reply(status=502, raw=b"<html><body><h1>502 Bad Gateway</h1></body></html>")
GARBAGE = "\ud800\x00\u202e{'action': \u0663} \uff21\uff23\uff34\uff29\uff2f\uff2e\uff1a\uff11 \U0001f642 \x1b[31m"


def long_valid_answer(request) -> Reply:
    """100 KB of reasoning, then a well-formed answer."""
    return Reply(text="I look around. " * 6_700 + "{'action': %s}" % first_valid_action(request))


def huge_valid_answer(request) -> Reply:
    """5 MB, then a well-formed answer: used, but the record keeps only what the parser read."""
    return Reply(text="x" * 5_000_000 + " {'action': %s}" % first_valid_action(request))


@dataclass(frozen=True)
class Fault:
    name: str
    replies: tuple[Reply | Callable[[Any], Reply], ...]  # one per HTTP attempt
    error_kind: str | None = None  # the action call's CallRecord.error_kind
    parse_kind: str | None = None  # its parsed["kind"]; None = a valid answer

    @property
    def valid(self) -> bool:
        return self.error_kind is None and self.parse_kind is None


def call_fault(name, replies, kind) -> Fault:
    return Fault(name, tuple(replies), kind, CALL_FAILED)


def fault_table(protocol: str) -> list[Fault]:
    gemini = protocol == "gemini"
    if gemini:
        refusals = [
            call_fault("finishReason SAFETY", [Reply(text="", finish_reason="SAFETY")], "blocked"),
            call_fault("SAFETY with partial text", [Reply(text="{'action': 1", finish_reason="SAFETY")], "blocked"),
            call_fault("promptFeedback.blockReason", [Reply(block_reason="PROHIBITED_CONTENT")], "blocked"),
            call_fault("200 with an empty body", [Reply(raw=b"")], "empty"),
        ]
    else:
        refusals = [
            call_fault("message.refusal", [Reply(refusal="I can't help with that.")], "blocked"),
            call_fault("finish_reason content_filter", [Reply(text="", finish_reason="content_filter")], "blocked"),
            call_fault("200 with an empty body", [Reply(raw=b"")] * 2, "bad_response"),
        ]
    cut = "MAX_TOKENS" if gemini else "length"
    return [
        Fault("a good answer", (good_action,)),
        call_fault("timeout on every attempt", [Reply(delay_s=TIMEOUT_S + 0.6)] * 2, "timeout"),
        Fault("429 with Retry-After, then an answer", (Reply(status=429, headers={"Retry-After": "0.05"}), good_action)),
        call_fault("429 asking to wait an hour", [Reply(status=429, headers={"Retry-After": "3600"})], "rate_limited"),
        call_fault("429 on every attempt", [Reply(status=429, headers={"Retry-After": "0"})] * 2, "rate_limited"),
        call_fault("500 on every attempt", [Reply(status=500)] * 2, "server_error"),
        call_fault("502 with an HTML page", [HTML_502] * 2, "server_error"),
        call_fault("401", [Reply(status=401)], "auth"),
        call_fault("403", [Reply(status=403)], "auth"),
        call_fault("400", [Reply(status=400)], "http_error"),
        call_fault("truncated JSON body", [Reply(raw=TRUNCATED_BODY)] * 2, "bad_response"),
        call_fault("connection dropped mid-body", [DROPPED] * 2, "connection"),
        call_fault("empty answer", [Reply(text="")], "empty"),
        *refusals,
        Fault("answer cut by the token limit", (Reply(text="The sofa is left, so {'action': ", finish_reason=cut),), None, NO_ANSWER),
        Fault("100 KB of brackets", (Reply(text="{[(" * 34_000),), None, NO_ANSWER),
        Fault("action 99 (out of range)", (Reply(text="{'action': 99}"),), None, OUT_OF_RANGE),
        Fault("action -1 (out of range)", (Reply(text="{'action': -1}"),), None, OUT_OF_RANGE),
        Fault("action 1e309", (Reply(text="{'action': 1e309}"),), None, NO_ANSWER),
        Fault("non-ASCII garbage", (Reply(text=GARBAGE),), None, NO_ANSWER),
    ]


# Faults on the stop call of the first two steps: an invalid stop answer counts as "not done".
STOP_FAULTS = {0: ("server_error", [Reply(status=503)] * 2), 1: ("timeout", [Reply(delay_s=TIMEOUT_S + 0.6)] * 2)}


def make_backend(protocol: str, base_url: str, timeout_s: float = TIMEOUT_S):
    if protocol == "gemini":
        settings = GeminiSettings(base_url=base_url, timeout_s=timeout_s, retry=FAST_RETRY)
        return GeminiBackend(settings, api_key=CANARY)
    settings = OpenAISettings(model="fake-vl", base_url=f"{base_url}/v1", timeout_s=timeout_s, retry=FAST_RETRY)
    return OpenAIBackend(settings, api_key=CANARY)


def run(env, backend, steps: int, out_dir):
    agent = make_agent("vlmnav", MethodSettings(), backend)
    goal = located_goal(env.scene, "bed")
    return run_episode(env, agent, backend, goal, max_steps=steps, out_dir=out_dir, seed=1)


@pytest.mark.parametrize("protocol", ["gemini", "openai"])
def test_every_fault_is_recorded_as_what_it_was_and_the_episode_goes_on(protocol, small_env, fake_server, tmp_path):
    table = fault_table(protocol)
    stop_replies = [reply for _, replies in STOP_FAULTS.values() for reply in replies]
    vlm = ScriptedVLM([reply for fault in table for reply in fault.replies], stop_replies)
    fake_server.responder = vlm

    result = run(small_env, make_backend(protocol, fake_server.url), len(table), tmp_path)

    assert result.error is None and result.end_reason == "max_steps" and result.steps == len(table)
    assert vlm.unused == 0  # every scripted reply was asked for: the retries happened as counted
    lines = read_steps(tmp_path / "steps.jsonl")
    assert [line["schema"] for line in lines] == ["vlmnav-step/1"] * len(table)
    for fault, line in zip(table, lines):
        record = line["record"]
        action, stop = record["calls"]
        assert (action["kind"], stop["kind"]) == ("action", "stop")
        assert action["error_kind"] == fault.error_kind, fault.name
        assert action["parsed"].get("kind") == fault.parse_kind, (fault.name, action["parsed"])
        assert record["action_valid"] is fault.valid, fault.name
        if fault.valid:
            assert record["fallback"] == "fallback:none" and record["action"] in record["valid_actions"]
        else:
            assert record["fallback"].startswith("fallback:") and record["fallback"] != "fallback:none", fault.name
            assert record["action_reason"], fault.name  # says why, in words
        if fault.error_kind:
            assert action["error"] and action["error_kind"] in ERROR_KINDS
            assert any(error.startswith("action: ") for error in record["errors"])
        assert len(action["raw_text"]) <= MAX_RAW_TEXT_CHARS + 100, fault.name
        # whatever happened, what was executed is one of the offered moves (or nothing)
        executed = record["executed"]["number"]
        assert executed is None or executed in record["valid_actions"], fault.name
    for step, (kind, _) in STOP_FAULTS.items():
        record = lines[step]["record"]
        assert record["calls"][1]["error_kind"] == kind and record["stop_valid"] is False and not record["stop"]
    # a 429 with a short Retry-After is waited out, and the answer is used
    recovered = next(i for i, fault in enumerate(table) if fault.name.startswith("429 with Retry-After"))
    assert lines[recovered]["record"]["calls"][0]["attempts"] == 2

    expected_kinds = Counter(f.error_kind for f in table if f.error_kind) + Counter(k for k, _ in STOP_FAULTS.values())
    assert result.vlm_error_kinds == dict(expected_kinds)
    assert result.vlm_errors == sum(expected_kinds.values())
    assert result.invalid_steps == sum(not f.valid for f in table)
    assert result.vlm_calls == 2 * len(table)
    assert CANARY_TAIL not in (tmp_path / "steps.jsonl").read_text()


@pytest.mark.parametrize("protocol", ["gemini", "openai"])
def test_long_answers_are_used_and_the_record_keeps_what_the_parser_read(protocol, small_env, fake_server, tmp_path):
    """100 KB and 5 MB answers, well-formed at the end. Apart from the fault table, with a
    timeout of seconds: on a loaded machine 5 MB took more than the table's 0.4 s a read, and a
    retry then answered with the next fault's reply."""
    vlm = ScriptedVLM([long_valid_answer, huge_valid_answer])
    fake_server.responder = vlm

    result = run(small_env, make_backend(protocol, fake_server.url, timeout_s=30.0), 2, tmp_path)

    assert result.error is None and result.steps == 2 and result.vlm_errors == 0 and result.invalid_steps == 0
    assert vlm.unused == 0 and len(fake_server.requests) == 4  # no retry: each answer was read once
    for line in read_steps(tmp_path / "steps.jsonl")[:-1]:
        record = line["record"]
        action = record["calls"][0]
        assert action["error_kind"] is None and action["parsed"]["valid"] and record["action_valid"]
        assert record["action"] in record["valid_actions"]
        assert len(action["raw_text"]) <= MAX_RAW_TEXT_CHARS + 100  # not the 5 MB


@pytest.mark.parametrize("protocol", ["gemini", "openai"])
def test_connection_refused_on_every_call(protocol, small_env, closed_port, tmp_path):
    result = run(small_env, make_backend(protocol, f"http://127.0.0.1:{closed_port}"), 2, tmp_path)
    assert result.error is None and result.steps == 2 and result.invalid_steps == 2
    assert result.vlm_error_kinds == {"connection": 4}
    for line in read_steps(tmp_path / "steps.jsonl")[:-1]:
        for call in line["record"]["calls"]:
            assert call["error_kind"] == "connection" and call["attempts"] == FAST_RETRY.max_attempts
            assert "refused" in call["error"].lower()


def test_a_backend_that_raises_is_a_recorded_fault_not_a_crash(small_env, tmp_path):
    result = run(small_env, RaisingBackend(f"bad state while holding {CANARY}"), 2, tmp_path)  # a bug, the key in its message
    assert result.error is None and result.steps == 2 and result.vlm_error_kinds == {"backend_crash": 4}
    text = (tmp_path / "steps.jsonl").read_text()
    assert "RuntimeError: bad state" in text and CANARY_TAIL not in text


# Faults that are not retried, so the evaluation's default retry policy adds no waits.
EVAL_FAULTS = [
    Fault("a good answer", (good_action,)),
    call_fault("401", [Reply(status=401)], "auth"),
    call_fault("finishReason SAFETY", [Reply(text="", finish_reason="SAFETY")], "blocked"),
    call_fault("empty answer", [Reply(text="")], "empty"),
    call_fault("400", [Reply(status=400)], "http_error"),
    Fault("action 99 (out of range)", (Reply(text="{'action': 99}"),), None, OUT_OF_RANGE),
    Fault("non-ASCII garbage", (Reply(text=GARBAGE),), None, NO_ANSWER),
]


def test_the_evaluation_counts_faults_in_summary_json(fake_server, tmp_path, monkeypatch):
    monkeypatch.setenv("GEMINI_API_KEY", CANARY)
    fake_server.responder = ScriptedVLM([reply for fault in EVAL_FAULTS for reply in fault.replies])
    settings = EvalSettings.of(method="vlmnav", vlm="gemini", model="fake-model", base_url=fake_server.url, episodes=1,
                            scenes=("compact_flat",), width=SMALL_WIDTH, height=SMALL_HEIGHT, max_steps=len(EVAL_FAULTS))
    evaluate(settings, tmp_path / "run", progress=False, print_table=False)

    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    calls = 2 * len(EVAL_FAULTS)
    errors = sum(1 for f in EVAL_FAULTS if f.error_kind)
    invalid = sum(1 for f in EVAL_FAULTS if not f.valid)
    assert summary["episodes_failed"] == 0 and summary["steps"] == len(EVAL_FAULTS)
    assert summary["vlm_calls"] == calls
    assert summary["vlm_error_rate"] == pytest.approx(errors / calls)
    assert summary["invalid_answer_rate"] == pytest.approx(invalid / calls)
    steps = read_lines(tmp_path / "run" / "steps.jsonl")
    assert [s["record"]["calls"][0]["error_kind"] for s in steps] == [f.error_kind for f in EVAL_FAULTS]
    assert [s["record"]["calls"][0]["parsed"].get("kind") for s in steps] == [f.parse_kind for f in EVAL_FAULTS]
    assert [s["event"]["usage"]["vlm_errors"] for s in steps] == [int(f.error_kind is not None) for f in EVAL_FAULTS]
    for file in (tmp_path / "run").rglob("*"):  # the replay images too (a JPEG cannot hold it, but look)
        if file.is_file():
            assert CANARY_TAIL.encode() not in file.read_bytes(), file
