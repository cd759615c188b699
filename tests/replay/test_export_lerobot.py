"""`export --format lerobot`: a LeRobot v3.0 dataset of real runs, read back two ways: with
pyarrow and PyAV against the run's own stored steps (always), and with LeRobot's own loader
(where the `lerobot` package is installed; skipped with the reason where it is not)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import av
import numpy as np
import pyarrow.parquet as pq
import pytest
from PIL import Image

from vlmnav_app.replay.export_lerobot import export_lerobot
from vlmnav_app.replay.export_runs import open_runs
from vlmnav_app.replay.reader import open_run

from tests.conftest import run_cli

try:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    LEROBOT_MISSING = ""
except Exception as error:  # not installed, or its torch/torchvision do not import
    LeRobotDataset = None
    LEROBOT_MISSING = f"LeRobot's loader does not import here ({type(error).__name__}: {str(error)[:120]}); " \
                      "pip install -e '.[lerobot]' (see README: it brings torch)"

V3_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
V3_VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
CAMERAS = ("observation.images.camera", "observation.images.annotated")


def export(run_dir: Path, out: Path) -> list:
    runs = open_runs(run_dir)
    episodes = [(run, episode) for run in runs for episode in run.episodes]
    export_lerobot(episodes, out)
    return episodes


def mean_abs(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(int) - b.astype(int)).mean())


def stored_rgb(path: Path, size: tuple[int, int]) -> np.ndarray:
    with Image.open(path) as image:
        return np.asarray(image.convert("RGB").resize((size[1], size[0])))


def decoded_frames(path: Path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        return [frame.to_ndarray(format="rgb24") for frame in container.decode(container.streams.video[0])]


@pytest.fixture(scope="module")
def console_dataset(console_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "console"
    return out, export(console_run, out)


@pytest.fixture(scope="module")
def eval_dataset(eval_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("lerobot") / "eval"
    return out, export(eval_run, out)


def test_info_json_is_v3_with_its_features(eval_dataset):
    out, episodes = eval_dataset
    info = json.loads((out / "meta/info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 1
    assert info["data_path"] == V3_DATA_PATH and info["video_path"] == V3_VIDEO_PATH
    assert info["total_episodes"] == len(episodes) == 2
    assert info["total_frames"] == sum(len(e.steps) for _, e in episodes)
    features = info["features"]
    for key in ("timestamp", "frame_index", "episode_index", "index", "task_index", "observation.state", "action",
                "action.chooser", "model.choice", "human.choice", "next.done", "next.success"):
        assert {"dtype", "shape", "names"} <= set(features[key]), key
    assert features["observation.state"]["names"] == ["x", "y", "yaw"]
    assert features["action"]["names"] == ["theta", "r", "stop"]
    for camera in CAMERAS:
        assert features[camera]["dtype"] == "video" and (out / V3_VIDEO_PATH.format(
            video_key=camera, chunk_index=0, file_index=0)).is_file()
    card = (out / "README.md").read_text()
    assert "vlmnav" in card and episodes[0][1].scene in card and "oracle" in card


def test_frames_match_the_run_step_by_step(eval_dataset):
    out, episodes = eval_dataset
    data = pq.read_table(out / V3_DATA_PATH.format(chunk_index=0, file_index=0)).to_pylist()
    steps = [(index, episode, position, step) for index, (_, episode) in enumerate(episodes)
             for position, step in enumerate(episode.steps)]
    assert len(data) == len(steps)
    for row, (index, episode, position, step) in zip(data, steps):
        executed = step.event["executed"]
        assert row["episode_index"] == index and row["frame_index"] == position
        assert row["timestamp"] == pytest.approx(position)  # 1 fps
        assert row["action"] == pytest.approx([executed["theta"], executed["r"], float(executed["stop"])], abs=1e-6)
        assert row["observation.state"] == pytest.approx(step.event["pose_seen"], abs=1e-4)
        assert row["action.chooser"] == "model" and row["model.choice"] == (executed["number"] if executed["number"] is not None else -1)
        last = position == len(episode.steps) - 1
        assert row["next.done"] == last
        assert row["next.success"] == (last and bool(episode.result.get("success") == 1))
    assert [r["index"] for r in data] == list(range(len(data)))
    tasks = pq.read_table(out / "meta/tasks.parquet").to_pylist()
    labels = {t["__index_level_0__"]: t["task_index"] for t in tasks}
    for row, (_, episode, _, step) in zip(data, steps):
        assert labels[episode.goals[step.subtask]] == row["task_index"]
    meta = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert [m["length"] for m in meta] == [len(e.steps) for _, e in episodes]
    assert meta[1]["dataset_from_index"] == meta[0]["dataset_to_index"] == len(episodes[0][1].steps)


def test_videos_hold_every_step_image_in_order(eval_dataset):
    out, episodes = eval_dataset
    steps = [step for _, episode in episodes for step in episode.steps]
    meta = pq.read_table(out / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    for camera, kind in zip(CAMERAS, ("raw", "annotated")):
        frames = decoded_frames(out / V3_VIDEO_PATH.format(video_key=camera, chunk_index=0, file_index=0))
        assert len(frames) == len(steps)
        size = frames[0].shape[:2]
        for frame, step in zip(frames, steps):
            assert mean_abs(frame, stored_rgb(step.images[kind], size)) < 10
        assert meta[1][f"videos/{camera}/from_timestamp"] == pytest.approx(len(episodes[0][1].steps))
        assert meta[1][f"videos/{camera}/to_timestamp"] == pytest.approx(len(steps))


def test_a_console_recording_keeps_who_chose_and_the_model_beside_the_human(console_dataset):
    out, episodes = console_dataset
    data = pq.read_table(out / V3_DATA_PATH.format(chunk_index=0, file_index=0)).to_pylist()
    steps = [step for _, episode in episodes for step in episode.steps]
    choosers = [row["action.chooser"] for row in data]
    assert {"model", "human", "teleop"} <= set(choosers)
    for row, step in zip(data, steps):
        executed = step.event["executed"]
        if row["action.chooser"] == "human":
            assert row["human.choice"] == executed["number"]
            vlm = step.event.get("vlm_choice")
            assert row["model.choice"] == (vlm if vlm is not None else step.event["decision"]["action"])
            assert row["model.choice"] >= 0
        elif row["action.chooser"] == "teleop":
            assert row["action.candidate"] == -1 and row["human.choice"] == -1
        else:
            assert row["human.choice"] == -1


def test_a_study_directory_becomes_one_dataset(console_run, tmp_path):
    study = tmp_path / "study"
    study.mkdir()
    (study / "study.json").write_text(json.dumps({"title": "t"}))
    for name in ("P01", "P02"):
        shutil.copytree(console_run, study / name)
    out = tmp_path / "dataset"
    done = run_cli("export", str(study), "--format", "lerobot", "--out", str(out))
    assert done.returncode == 0, done.stderr
    info = json.loads((out / "meta/info.json").read_text())
    one = open_run(console_run)
    assert info["total_episodes"] == 2 * len(one.episodes)
    assert info["total_frames"] == 2 * sum(len(e.steps) for e in one.episodes)
    again = run_cli("export", str(study), "--format", "lerobot", "--out", str(out))
    assert again.returncode == 2 and again.stderr.count("\n") == 1 and "new or empty folder" in again.stderr


@pytest.mark.skipif(LeRobotDataset is None, reason=LEROBOT_MISSING or "lerobot")
def test_lerobot_own_loader_reads_the_export(eval_dataset):
    out, episodes = eval_dataset
    dataset = LeRobotDataset("local/vlmnav", root=out)  # offline: the root holds it all
    steps = [(episode, step) for _, episode in episodes for step in episode.steps]
    assert dataset.num_episodes == len(episodes) and dataset.num_frames == len(steps) == len(dataset)
    for index, (episode, step) in enumerate(steps):
        item = dataset[index]
        executed = step.event["executed"]
        assert item["action"].tolist() == pytest.approx([executed["theta"], executed["r"], float(executed["stop"])],
                                                       abs=1e-6)
        assert item["task"] == episode.goals[step.subtask]
    image = dataset[len(steps) - 1]["observation.images.camera"]  # (C, H, W) floats in [0, 1]
    decoded = (image.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    assert mean_abs(decoded, stored_rgb(steps[-1][1].images["raw"], decoded.shape[:2])) < 10
