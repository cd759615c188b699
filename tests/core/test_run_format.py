"""One run format (core/run_format.py): the same episode run through `episode`, `eval` and the
console's recorder leaves the same step lines (apart from the episode id, the front end's
extras, the images' names and the times), the same replay images byte for byte, and a manifest
and summary line each; the replay reads all three the same way. Real pybullet, the real method
and the oracle; nothing mocked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vlmnav_app.core.recorder import Recorder
from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.web.serve_settings import console_settings
from vlmnav_app.core.build import build_episode
from vlmnav_app.core.replay_log import StepReplayLog
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.evaluation.episode_loop import run_episode as eval_episode
from vlmnav_app.evaluation.episode_set import Episode, GoalSpec
from vlmnav_app.evaluation.resources import WorkerResources
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation.store import append_lines
from vlmnav_app.jsonl import dumps_line
from vlmnav_app.replay.reader import open_run
from vlmnav_app.runner import run_episode as runner_episode
from vlmnav_app.types import Goal

SCENE, CATEGORY, SEED = "compact_flat", "bed", 3
TIMES = {"wall_time_s", "latency_s", "timings_ms"}  # how long things took: differ run to run


def without_times(value):
    if isinstance(value, dict):
        return {k: without_times(v) for k, v in value.items() if k not in TIMES}
    if isinstance(value, list):
        return [without_times(v) for v in value]
    return value


def lines_of(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def comparable(line: dict) -> dict:
    """A step line less what may differ between front ends: the id, the extras, image names, times."""
    kept = {k: v for k, v in line.items() if k not in ("episode_id", "extras", "images")}
    return without_times(kept)


def image_bytes(run: Path, line: dict) -> dict[str, bytes]:
    return {kind: (run / name).read_bytes() for kind, name in line["images"].items()}


def console_run(out: Path):
    session = EpisodeSession(console_settings(vlm="oracle", method="vlmnav", scene=SCENE, seed=SEED, mode="auto"),
                             recorder=Recorder(out))
    try:
        session.load()
        session.set_goal(Goal.of_category(CATEGORY))
        session.new_episode(seed=SEED)
        start = session.start_pose
        while not session.counters.done:
            session.auto_step()
    finally:
        session.close()
    return start


def episode_run(out: Path, start) -> None:
    parts = build_episode(EpisodeSettings(method="vlmnav", vlm="oracle"), SCENE, seed=SEED)
    try:
        runner_episode(parts.env, parts.agent, parts.backend, Goal.of_category(CATEGORY), seed=SEED, start=start,
                       out_dir=out, metadata={"method": "vlmnav"})
    finally:
        parts.close()


def eval_run(out: Path, start, monkeypatch) -> None:
    """eval's own episode loop and replay writer, streaming into steps.jsonl as its worker does."""
    monkeypatch.setattr("vlmnav_app.evaluation.episode_loop.episode_seed", lambda base, episode_id: SEED)
    settings = EvalSettings.of(method="vlmnav", vlm="oracle", success_distance_m=1.0)
    resources = WorkerResources(settings, None)
    out.mkdir()
    try:
        episode = Episode(id="probe", scene=SCENE, start=start, goals=(GoalSpec(kind="object", category=CATEGORY),))
        eval_episode(episode, 0, settings, resources,
                     lambda steps: append_lines(out / "steps.jsonl", [dumps_line(s) for s in steps]),
                     StepReplayLog(out))
    finally:
        resources.close()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    monkeypatch = pytest.MonkeyPatch()
    base = tmp_path_factory.mktemp("runs")
    try:
        start = console_run(base / "console")
        episode_run(base / "episode", start)
        eval_run(base / "eval", start, monkeypatch)
    finally:
        monkeypatch.undo()
    return base


def test_episode_eval_and_console_write_the_same_step_lines(runs):
    lines = {name: lines_of(runs / name / "steps.jsonl") for name in ("episode", "eval", "console")}
    assert len(lines["episode"]) >= 3
    assert [comparable(line) for line in lines["eval"]] == [comparable(line) for line in lines["episode"]]
    assert [comparable(line) for line in lines["console"]] == [comparable(line) for line in lines["episode"]]
    assert {line["schema"] for name in lines for line in lines[name]} == {"vlmnav-step/1"}
    # only the console adds extras: who it was, in which mode
    assert all(line["extras"] == {} for line in lines["episode"] + lines["eval"])
    assert {line["extras"]["mode"] for line in lines["console"]} == {"auto"}
    assert lines["console"][-1]["event"]["executed"]["stop"] is True


def test_the_replay_images_are_the_same_bytes(runs):
    first = {name: lines_of(runs / name / "steps.jsonl") for name in ("episode", "eval", "console")}
    for index, line in enumerate(first["episode"]):
        expected = image_bytes(runs / "episode", line)
        assert set(expected) == {"annotated", "raw", "map"}
        for name in ("eval", "console"):
            assert image_bytes(runs / name, first[name][index]) == expected, (name, index)


def test_each_front_end_leaves_a_manifest_and_the_replay_reads_them_alike(runs):
    kinds = {}
    for name in ("episode", "console"):
        manifest = json.loads((runs / name / "run.json").read_text())
        assert manifest["schema"] == "vlmnav-run/1" and manifest["front_end"] == name
        kinds[name] = open_run(runs / name)
    console, episode = kinds["console"].episodes, kinds["episode"].episodes
    assert len(console) == len(episode) == 1
    assert console[0].backend_name == episode[0].backend_name == "oracle"
    assert console[0].method == episode[0].method == "vlmnav" and console[0].scene == episode[0].scene == SCENE
    assert [s.event["executed"] for s in console[0].steps] == [s.event["executed"] for s in episode[0].steps]
    assert console[0].result["success"] is True and episode[0].result["success"] is True
    summary_ids = [line["episode_id"] for line in lines_of(runs / "console" / "episodes.jsonl")]
    assert summary_ids == [console[0].id]
