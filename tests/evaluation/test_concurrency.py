"""`eval --concurrency N`: N episodes in flight at once in one process, against the real Gemini
SDK and the loopback fake server, with the same results as one at a time."""

import os
import threading
from dataclasses import replace

import pytest

from vlmnav_app.evaluation.generate import GenerateSettings, generate_to_file
from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation.store import read_lines
from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply, prompt_following

from tests.evaluation.test_runner import without_timing

pytestmark = pytest.mark.slow
SCENE = "compact_flat"
IN_FLIGHT = 3


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("episodes") / "four.json"
    generate_to_file(GenerateSettings(task="objectnav", per_scene=4, scenes=(SCENE,), seed=5), path)
    return path


def test_n_episodes_are_in_flight_at_once(episode_file, tmp_path, monkeypatch):
    # Every episode's first step sends two calls (action + stop): the barrier lets them through
    # only when all N episodes' calls are at the server together, which one at a time cannot do.
    all_in_flight = threading.Barrier(2 * IN_FLIGHT, timeout=60)
    passed: list[bool] = []
    lock = threading.Lock()
    state = {"now": 0, "peak": 0}

    def responder(request) -> Reply:
        with lock:
            state["now"] += 1
            state["peak"] = max(state["peak"], state["now"])
        try:
            if len(passed) < 2 * IN_FLIGHT:
                try:
                    all_in_flight.wait()
                    passed.append(True)
                except threading.BrokenBarrierError:
                    passed.append(False)
            return prompt_following(request)
        finally:
            with lock:
                state["now"] -= 1

    monkeypatch.setenv("GEMINI_API_KEY", "test-key")
    with FakeVLMServer(responder) as server:
        settings = EvalSettings.of(method="vlmnav", vlm="gemini", model="fake-model", base_url=server.url,
                                episodes=IN_FLIGHT, episode_file=str(episode_file), width=128, height=72, max_steps=2)
        summary = evaluate(settings, tmp_path / "run", concurrency=IN_FLIGHT, progress=False, print_table=False).summary
    assert passed[: 2 * IN_FLIGHT] == [True] * (2 * IN_FLIGHT)
    assert state["peak"] == 2 * IN_FLIGHT
    assert summary["episodes_failed"] == 0 and summary["episodes_run"] == IN_FLIGHT
    steps = read_lines(tmp_path / "run" / "steps.jsonl")
    assert summary["steps"] == len(steps) == 2 * IN_FLIGHT


def _run(episode_file, out, concurrency):
    settings = EvalSettings.of(method="vlmnav", vlm="oracle", width=128, height=72, max_steps=8,
                            episode_file=str(episode_file))
    summary = evaluate(settings, out, concurrency=concurrency, progress=False, print_table=False).summary
    episodes = {r["episode_id"]: without_timing(r) for r in read_lines(out / "episodes.jsonl")}
    steps = sorted((s["episode_id"], s["event"]["subtask"], s["event"]["index"], str(without_timing(s)))
                   for s in read_lines(out / "steps.jsonl"))
    return summary, episodes, steps


def test_the_oracle_gives_the_same_results_at_any_concurrency(episode_file, tmp_path):
    one, episodes_one, steps_one = _run(episode_file, tmp_path / "one", 1)
    four, episodes_four, steps_four = _run(episode_file, tmp_path / "four", 4)
    assert one["episodes_run"] == four["episodes_run"] == 4 and four["episodes_failed"] == 0
    assert episodes_one == episodes_four
    assert steps_one == steps_four
    assert four["steps"] == len(steps_four)
    assert without_timing(one) == without_timing(four)  # SR, SPL, steps, collisions, calls...


def test_concurrency_or_workers_below_one_is_a_one_line_error(episode_file, tmp_path):
    from vlmnav_app.errors import UserError

    settings = EvalSettings.of(method="vlmnav", vlm="oracle", episode_file=str(episode_file))
    with pytest.raises(UserError, match="--concurrency"):
        evaluate(settings, tmp_path / "a", concurrency=0, progress=False, print_table=False)
    with pytest.raises(UserError, match="--workers"):
        evaluate(settings, tmp_path / "b", workers=0, progress=False, print_table=False)


def test_ctrl_c_with_episodes_in_flight_leaves_the_summary_equal_to_the_disk(episode_file, tmp_path):
    """SIGINT while several episodes wait for the model: the summary counts exactly the lines on
    disk, no step of an unfinished episode stays, and the same command resumes to the end."""
    import signal
    import time

    from tests.conftest import start_cli
    from tests.evaluation.test_runner import assert_summary_matches_disk

    with FakeVLMServer(lambda request: replace(prompt_following(request), delay_s=0.3)) as server:
        out = tmp_path / "interrupted"
        args = ["eval", "--method", "vlmnav", "--vlm", "gemini", "--model", "fake-model", "--base-url", server.url,
                "--episode-file", str(episode_file), "--width", "128", "--height", "72", "--max-steps", "3",
                "--concurrency", "2", "--quiet", "--out", str(out)]
        env = {**os.environ, "GEMINI_API_KEY": "test-key"}
        process = start_cli(*args, env=env)
        deadline = time.monotonic() + 120
        while not read_lines(out / "episodes.jsonl") if (out / "episodes.jsonl").exists() else True:
            assert process.poll() is None, process.communicate()
            assert time.monotonic() < deadline, "no episode finished in time"
            time.sleep(0.02)
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
        assert process.returncode == 130, stderr
        assert "interrupted:" in stderr and "Traceback" not in stderr, stderr
        summary = assert_summary_matches_disk(out)
        assert summary["episodes_run"] < 4, "the run finished before the signal"

        resumed = start_cli(*args, env=env)
        _, stderr = resumed.communicate(timeout=180)
        assert resumed.returncode == 0, stderr
        summary = assert_summary_matches_disk(out)
        assert summary["episodes_run"] == 4 and summary["episodes_failed"] == 0


def test_episodes_in_flight_lease_their_own_env_over_one_world_per_scene():
    import numpy as np

    from vlmnav_app.evaluation.resources import WorkerResources
    from vlmnav_app.types import Goal

    resources = WorkerResources(EvalSettings.of(method="vlmnav", vlm="oracle", width=64, height=36), None)
    try:
        with resources.env(SCENE) as first, resources.env(SCENE) as second:
            assert first is not second  # each episode's pose, goal and path are its own
            assert first.world._world is second.world._world  # the static world is shared
            assert first.occupancy is second.occupancy
            goal = Goal(kind="object", category="bed")
            a, _ = first.reset(seed=1, goal=goal)
            b, _ = second.reset(seed=2, goal=goal)
            assert first.pose != second.pose
            again, _ = first.reset(seed=2, goal=goal)  # the same pose gives the same images
            assert np.array_equal(again.rgb, b.rgb) and np.array_equal(again.depth, b.depth)
        with resources.env(SCENE) as reused:
            assert reused in (first, second)  # a returned env serves the next episode
        assert resources.built == 2
    finally:
        resources.close()
    assert first.world._world.client is None  # the pool closed the world it owned
