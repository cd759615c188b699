"""The replay data the three writers share (core/replay_log.py) and the reader of the three kinds."""

from __future__ import annotations

import json
import shutil

import pytest

from vlmnav_app.core.recorder import DECISIONS_FILE, STEPS_FILE
from vlmnav_app.core.replay_log import IMAGE_KINDS
from vlmnav_app.core.run_format import STEP_SCHEMA
from vlmnav_app.errors import UserError
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.jsonl import read_jsonl_objects
from vlmnav_app.replay.reader import open_run
from vlmnav_app.replay.scene_check import check_scene
from vlmnav_app.replay.texts import step_texts
from vlmnav_app.vlm.images import decode_jpeg


def step_lines(path):
    return [r for r in read_jsonl_objects(path / "steps.jsonl").rows if "event" in r]


@pytest.mark.parametrize("fixture", ["episode_run", "eval_run", "console_run"])
def test_every_step_line_has_the_event_and_its_images(fixture, request):
    path = request.getfixturevalue(fixture)
    lines = step_lines(path)
    assert lines, "no replay data written"
    for line in lines:
        assert line["schema"] == STEP_SCHEMA and line["scene_digest"]
        event = line["event"]
        assert {"pose_seen", "executed", "outcome", "usage"} <= set(event) and "record" not in event
        kinds = set(line["images"])
        expected = {"raw"} if event["executed"]["chooser"] == "teleop" else set(IMAGE_KINDS)
        assert kinds == expected
        for name in line["images"].values():
            image = decode_jpeg((path / name).read_bytes())
            assert image.ndim == 3 and image.shape[2] == 3


@pytest.mark.parametrize("fixture,kind,episodes", [("episode_run", "episode", 1), ("eval_run", "eval", 2),
                                                    ("console_run", "console", 1)])
def test_the_reader_finds_every_step_of_each_kind(fixture, kind, episodes, request):
    path = request.getfixturevalue(fixture)
    run = open_run(path)
    assert run.kind == kind and len(run.episodes) == episodes and not run.notes
    assert sum(len(e.steps) for e in run.episodes) == len(step_lines(path))
    for episode in run.episodes:
        assert episode.scene and episode.goals[0] and episode.result
        for step in episode.steps:
            assert all(p.is_file() and path.resolve() in p.parents for p in step.images.values())
        assert not check_scene(episode, run).note  # the bundled scene has not changed


def test_a_console_recording_keeps_every_step_and_who_chose(console_run):
    run = open_run(console_run)
    choosers = [s.event["executed"]["chooser"] for s in run.episodes[0].steps]
    assert choosers == ["vlm", "vlm", "human", "teleop", "vlm"]
    human = run.episodes[0].steps[2]
    decision = read_jsonl_objects(console_run / DECISIONS_FILE).rows[0]
    # The decision line names the step's images instead of writing the same view twice.
    assert decision["images"] == {k: str(p.relative_to(console_run.resolve())) for k, p in human.images.items()}
    texts = step_texts(human, run.episodes[0].backend)
    assert "by a human" in texts.chosen and "[action]" in texts.answer and "TASK" in texts.prompt


def test_eval_without_replay_images_keeps_the_events_and_the_fingerprint(tmp_path):
    from vlmnav_app.evaluation.runner import evaluate

    settings = EvalSettings.of(vlm="oracle", episodes=1, max_steps=2, replay_images=False)
    assert settings.result_settings() == EvalSettings.of(vlm="oracle", episodes=1, max_steps=2).result_settings()
    evaluate(settings, tmp_path / "run", progress=False, print_table=False)
    lines = step_lines(tmp_path / "run")
    assert len(lines) == 2 and all(line["images"] == {} for line in lines)
    assert not (tmp_path / "run" / "images").exists() or not any((tmp_path / "run" / "images").iterdir())


def test_image_names_that_leave_the_run_are_not_followed(episode_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(episode_run, copy)
    (tmp_path / "secret.jpg").write_bytes(b"\xff\xd8not yours")
    lines = (copy / "steps.jsonl").read_text().splitlines()
    first = json.loads(lines[0])
    first["images"] = {"annotated": "../secret.jpg", "raw": "/etc/passwd", "map": ["x"]}
    (copy / "steps.jsonl").write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    step = open_run(copy).episodes[0].steps[0]
    assert step.images == {}


def test_a_changed_scene_is_named(episode_run, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(episode_run, copy)
    text = (copy / "steps.jsonl").read_text()
    digest = json.loads(text.splitlines()[0])["scene_digest"]
    (copy / "steps.jsonl").write_text(text.replace(digest, "0123456789abcdef"))
    run = open_run(copy)
    note = check_scene(run.episodes[0], run).note
    assert "changed since this run was recorded" in note and "0123456789abcdef" in note


def test_a_directory_that_is_no_run_is_one_line(tmp_path):
    with pytest.raises(UserError, match="not a run to replay"):
        open_run(tmp_path)


def test_a_failed_step_line_gives_its_images_back(tmp_path, monkeypatch):
    """A full disk while the step line is written: no image stays that no line names."""
    from vlmnav_app.core import recorder as recording
    from vlmnav_app.core.recorder import Recorder, RecordingError

    recorder = Recorder(tmp_path / "rec", session_id="S1")
    written = {}

    from tests.replay.events import teleop_result

    def full(*args, **kwargs):
        written["seen"] = bool(list((tmp_path / "rec" / "images").iterdir()))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(recording, "_append_whole", full)
    with pytest.raises(RecordingError, match="No space left"):
        recorder.record_step(None, teleop_result(), 1, {})
    assert written == {"seen": True}  # the image was on disk before the line was tried
    assert not list((tmp_path / "rec" / "images").iterdir())
    assert not (tmp_path / "rec" / STEPS_FILE).exists() or not (tmp_path / "rec" / STEPS_FILE).read_bytes()


def test_a_missing_image_shows_a_placeholder_and_the_viewer_goes_on(episode_run, tmp_path):
    from vlmnav_app.replay.app import ReplayApp, replay_server

    copy = tmp_path / "copy"
    shutil.copytree(episode_run, copy)
    run = open_run(copy)
    step = run.episodes[0].steps[1]
    step.images["annotated"].unlink()  # gone after the run was opened
    app = ReplayApp(run, server=replay_server("127.0.0.1", 0))
    try:
        app.show(1)
        assert app.position == 1
        shown = decode_jpeg(app.panels.annotated._data)  # the placeholder, not the step before's view
        assert shown.shape[1] == app.settings.image_width
        assert app.panels.map._data == step.images["map"].read_bytes()
    finally:
        app.close()
