"""`vlmnav-app eval --timeout S --retries N`: how long an evaluation waits for a remote VLM.
A server that stalls on every call is given up on after one attempt of S seconds, each call
recorded as a `timeout`; the run ends normally; resuming it with other waits is accepted (they
are not part of the run's fingerprint), other results-changing settings still are not."""

from __future__ import annotations

from vlmnav_app.evaluation.store import read_lines
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply

from tests.conftest import run_cli

from .conftest import SMALL_HEIGHT, SMALL_WIDTH, assert_one_line_error, clean_env


def eval_argv(base_url: str, out, *extra: str) -> list[str]:
    return ["eval", "--method", "vlmnav", "--vlm", "gemini", "--model", "fake-model", "--base-url", base_url,
            "--episodes", "1", "--scenes", "compact_flat", "--max-steps", "2", "--width", str(SMALL_WIDTH),
            "--height", str(SMALL_HEIGHT), "--quiet", "--out", str(out), *extra]


def test_timeout_and_retries_bound_the_wait_for_a_stalled_server(tmp_path):
    env = clean_env(GEMINI_API_KEY="test-key-123")
    out = tmp_path / "run"
    with FakeVLMServer(responder=lambda request: Reply(delay_s=5.0)) as server:
        process = run_cli(*eval_argv(server.url, out, "--timeout", "0.5", "--retries", "0"), env=env, timeout=120)
        assert process.returncode == 0, process.stderr
        calls = [call for step in read_lines(out / "steps.jsonl") for call in step["record"]["calls"]]
        assert calls and all(c["error_kind"] == "timeout" and c["attempts"] == 1 for c in calls)
        # One HTTP request per call: no retry (the defaults would make 5, of 60 s each).
        assert len(server.requests) == len(calls)

        # Other waits on resume: accepted, nothing is rerun (the episode is finished).
        again = run_cli(*eval_argv(server.url, out, "--timeout", "2", "--retries", "1"), env=env, timeout=120)
        assert again.returncode == 0, again.stderr
        assert len(read_lines(out / "episodes.jsonl")) == 1

    changed = run_cli(*eval_argv(server.url, out, "--timeout", "2", "--no-slide"), env=env, timeout=120)
    assert_one_line_error(changed, "different settings", "allow_slide")


def test_bad_timeout_and_retries_are_one_line(tmp_path):
    for flag, value, words in (("--timeout", "0", "--timeout"), ("--retries", "-1", "--retries")):
        process = run_cli(*eval_argv("http://127.0.0.1:9", tmp_path / flag, flag, value), env=clean_env(), timeout=60)
        assert_one_line_error(process, *words)
