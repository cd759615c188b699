"""An evaluation with a real remote backend (the google-genai SDK against the loopback fake
server): the action and stop calls of a step are in flight together, and the tokens the server
reports reach the summary."""

import threading

import pytest

from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation.store import read_lines
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply

pytestmark = pytest.mark.slow
STEPS = 3


def test_action_and_stop_calls_overlap_and_usage_is_summed(tmp_path, monkeypatch):
    both_in_flight = threading.Barrier(2, timeout=20)  # passes only if a step's two calls overlap
    overlapped: list[bool] = []

    def responder(request) -> Reply:
        try:
            both_in_flight.wait()
            overlapped.append(True)
        except threading.BrokenBarrierError:
            overlapped.append(False)
            both_in_flight.reset()
        return Reply(text="I see a hallway. {'action': 1, 'done': 0}", input_tokens=1000, output_tokens=50)

    monkeypatch.setenv("GEMINI_API_KEY", "test-key")
    with FakeVLMServer(responder) as server:
        settings = EvalSettings.of(method="vlmnav", vlm="gemini", model="fake-model", base_url=server.url,
                                episodes=1, scenes=("compact_flat",), width=128, height=72, max_steps=STEPS)
        summary = evaluate(settings, tmp_path / "run", progress=False, print_table=False).summary
        requests = len(server.requests)
    assert summary["episodes_failed"] == 0
    assert requests == 2 * STEPS and overlapped == [True] * (2 * STEPS)
    assert summary["vlm_calls"] == 2 * STEPS and summary["vlm_calls_per_step"] == 2.0
    assert summary["input_tokens"] == 1000 * 2 * STEPS and summary["output_tokens"] == 50 * 2 * STEPS
    steps = read_lines(tmp_path / "run" / "steps.jsonl")
    assert all("test-key" not in str(step) for step in steps)
