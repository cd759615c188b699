"""Whole episodes: the real simulator, the real method, real backends (oracle, or the real
google-genai SDK against the loopback fake server)."""

import json

import pytest

from vlmnav_app.method import make_agent
from vlmnav_app.method.settings import MethodSettings
from vlmnav_app.runner import run_episode
from vlmnav_app.scenes.goals import located_goal
from vlmnav_app.runner.records import read_steps
from vlmnav_app.vlm.gemini import GeminiBackend, GeminiSettings
from vlmnav_app.vlm.oracle import ORACLE_LABEL, OracleBackend
from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import Reply, is_stop_question

from .conftest import QUICK, prompt_following

SECRET = "test-key-Zq8SECRET27182"


def oracle_episode(env, category, out_dir=None, **kwargs):
    backend = OracleBackend()
    agent = make_agent("vlmnav", MethodSettings(), backend)
    return run_episode(env, agent, backend, located_goal(env.scene, category), out_dir=out_dir, **kwargs)


@pytest.mark.parametrize("scene_name, category", QUICK)
def test_oracle_with_vlmnav_reaches_the_goal(envs, scene_name, category):
    result = oracle_episode(envs(scene_name), category)
    assert result.success and result.end_reason == "stop", result
    assert result.final_distance_m == 0.0 and 0.0 < result.spl <= 1.0
    assert result.path_length_m >= result.shortest_path_m * 0.98  # nothing beats the geodesic (1-2% grid error)
    # action + stop per step, and one more action call on the step of a first yes (its redraw)
    assert 2 * result.steps < result.vlm_calls <= 2 * result.steps + result.steps // 2 + 1
    assert result.backend == ORACLE_LABEL


def test_records_the_run_format_a_line_per_step_and_the_summary(envs, tmp_path):
    result = oracle_episode(envs("compact_flat"), "plant", out_dir=tmp_path / "run")
    steps = read_steps(tmp_path / "run" / "steps.jsonl")
    [summary] = read_steps(tmp_path / "run" / "episodes.jsonl")
    manifest = json.loads((tmp_path / "run" / "run.json").read_text())
    assert manifest["schema"] == "vlmnav-run/1" and manifest["front_end"] == "episode"
    assert manifest["backend"] == "oracle" and manifest["backend_label"] == ORACLE_LABEL
    assert manifest["goal"]["category"] == "plant" and manifest["allow_slide"] is True
    assert {line["schema"] for line in steps} == {"vlmnav-step/1"} and summary["schema"] == "vlmnav-run-episode/1"
    assert {line["episode_id"] for line in steps} == {summary["episode_id"]} == {"episode"}
    assert [line["event"]["index"] for line in steps] == list(range(result.steps))
    assert summary["success"] is True and summary["backend"] == ORACLE_LABEL
    assert summary["steps"] == result.steps and summary["spl"] == pytest.approx(result.spl)
    assert summary["metadata"]["goal"]["category"] == "plant"
    last = steps[-1]["event"]
    assert last["executed"]["stop"] is True and last["outcome"]["in_region"] is True
    assert steps[-1]["measures"]["path_length_m"] == pytest.approx(result.path_length_m)
    for line in steps:
        assert (tmp_path / "run" / line["images"]["annotated"]).stat().st_size > 1000
        record = line["record"]
        assert record["calls"][0]["raw_text"].startswith("Oracle (privileged):")
        redraw = bool(record["details"].get("first_yes_redraw"))  # stop.first_yes_redraw
        usage = line["event"]["usage"]
        assert usage["vlm_calls"] == 2 + redraw and usage["image_bytes"] == 0  # the oracle sends nothing
    # consecutive lines chain: each step starts where the previous one ended
    for before, after in zip(steps, steps[1:]):
        assert after["event"]["outcome"]["pose_before"] == before["event"]["outcome"]["pose"]


def test_the_step_limit_never_credits_success(envs):
    result = oracle_episode(envs("compact_flat"), "bed", max_steps=2)
    assert result.end_reason == "max_steps" and not result.success and result.spl == 0.0
    assert result.steps == 2


def test_gemini_faults_become_invalid_steps_not_crashes(envs, fake_vlm, tmp_path):
    """Action-call faults on three steps: a timeout, an empty answer, a blocked candidate."""
    faults = {1: Reply(delay_s=1.5), 2: Reply(text=""), 3: Reply(text="", finish_reason="SAFETY")}
    action_calls = []

    def responder(request):
        if is_stop_question(request):
            return prompt_following(request)
        action_calls.append(request)
        return faults.get(len(action_calls) - 1, prompt_following(request))

    fake_vlm.responder = responder
    settings = GeminiSettings(base_url=fake_vlm.url, timeout_s=1.0, retry=RetryPolicy(max_attempts=1))
    backend = GeminiBackend(settings, api_key=SECRET)
    agent = make_agent("vlmnav", MethodSettings(), backend)
    env = envs("compact_flat")
    result = run_episode(env, agent, backend, located_goal(env.scene, "bed"), max_steps=5, out_dir=tmp_path, seed=1)

    assert result.error is None and result.end_reason == "max_steps" and result.steps == 5
    lines = read_steps(tmp_path / "steps.jsonl")
    errors = [line["record"]["calls"][0]["error"] for line in lines]
    assert errors[0] is None and errors[4] is None
    assert errors[1].startswith("timeout") and errors[2].startswith("empty answer") and errors[3] == "blocked: finish reason SAFETY"
    assert [line["record"]["fallback"] != "fallback:none" for line in lines] == [False, True, True, True, False]
    assert result.invalid_steps == 3 and result.vlm_errors == 3
    # real JPEGs went over the wire, and the records say how many bytes
    assert all(line["event"]["usage"]["image_bytes"] > 5000 and line["event"]["usage"]["images_sent"] == 2
               for line in lines)
    assert result.model == "fake-vlm-001"
    assert SECRET not in (tmp_path / "steps.jsonl").read_text()


def test_a_crash_ends_the_episode_with_its_records(envs, tmp_path):
    class CrashingAgent(type(make_agent("vlmnav", MethodSettings(), OracleBackend()))):
        def propose(self, obs):
            if self.step_index == 2:
                raise RuntimeError("navigability exploded")
            return super().propose(obs)

    backend = OracleBackend()
    agent = CrashingAgent(MethodSettings(), backend)
    env = envs("compact_flat")
    result = run_episode(env, agent, backend, located_goal(env.scene, "bed"), out_dir=tmp_path)
    assert result.end_reason == "error" and result.error == "RuntimeError: navigability exploded"
    assert len(read_steps(tmp_path / "steps.jsonl")) == 2
    [summary] = read_steps(tmp_path / "episodes.jsonl")
    assert "navigability exploded" in summary["metadata"]["traceback"]
    assert summary["success"] is False and summary["end_reason"] == "error"
