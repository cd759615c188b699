"""`vlmnav-app export RUN --format lerobot --out DIR`: the run's episodes as a LeRobot v3.0
dataset (layout: lerobot_layout.py), one frame per step:

- `observation.images.camera` and `observation.images.annotated` (videos): the camera image and
  what the VLM saw (a teleop move has no drawing: its camera image stands in);
- `observation.state` = the pose (x, y, yaw) where the frame was seen; `action` = the executed
  polar action (theta, r, stop); `action.candidate`, `action.chooser` (model / human / teleop),
  `model.choice` beside `human.choice`; `next.collided`, `next.distance_to_goal`, `next.done`,
  `next.success` (the episode's success, on its last frame);
- the goal as the task text (meta/tasks.parquet; a GOAT subtask's own goal on its frames).

A step is a decision, not a clock tick: `fps` frames a second is the dataset's time axis (one
step a second by default), and `timestamp` = frame_index / fps as LeRobot requires. Frames are
written as they are read (the data rows are small; the images go straight to the encoders).
The dataset card (README.md) names the method, backend and scene of every episode.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from PIL import Image

from ..errors import UserError
from . import export_fields as fields
from .export_limits import progress
from .lerobot_layout import (ANNOTATED, CAMERA, DATA_PATH, DEFAULT_FEATURES, EPISODES_PATH, INFO_PATH, STATS_PATH,
                             STEP_FEATURES, TASKS_PANDAS_METADATA, TASKS_PATH, VIDEO_KEYS, info_json, video_feature)
from .lerobot_video import CameraVideo, VideoSettings
from .reader import ReplayEpisode, ReplayRun, ReplayStep


@dataclass(frozen=True)
class LeRobotSettings:
    fps: int = 1  # steps a second on the dataset's time axis
    video: VideoSettings = VideoSettings()


@dataclass(frozen=True)
class Written:
    episodes: int
    frames: int
    bytes: int


def export_lerobot(episodes: list[tuple[ReplayRun, ReplayEpisode]], out: Path,
                   settings: LeRobotSettings = LeRobotSettings(), show_progress: bool = False) -> Written:
    """Write the dataset into `out` (a new or empty folder)."""
    _check_out(out)
    writer = _DatasetWriter(out, settings, _frame_size(episodes))
    total = sum(len(episode.steps) for _, episode in episodes)
    frames = ((run, episode, position) for run, episode in episodes for position in range(len(episode.steps)))
    try:
        for run, episode, position in progress(frames, total, "lerobot", show_progress):
            writer.add(run, episode, position)
    finally:
        writer.close()
    writer.finish(episodes)
    size = sum(path.stat().st_size for path in out.rglob("*") if path.is_file())
    return Written(len(episodes), total, size)


def _check_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UserError(f"--out {out}: a LeRobot dataset is written into a new or empty folder")
    if not out.parent.is_dir():
        raise UserError(f"--out {out}: the folder {out.parent} does not exist")


def _frame_size(episodes: list[tuple[ReplayRun, ReplayEpisode]]) -> tuple[int, int]:
    """(height, width) of the first stored camera image, made even (yuv420p); every frame is this size."""
    for _, episode in episodes:
        for step in episode.steps:
            path = step.images.get("raw") or step.images.get("annotated")
            if path is not None:
                with Image.open(path) as image:
                    return image.height - image.height % 2, image.width - image.width % 2
    raise UserError("nothing to export: no step of these episodes kept a camera image (recorded with --no-images?)")


def _rgb(path: Path | None, size: tuple[int, int]) -> np.ndarray:
    if path is None:
        return np.zeros((*size, 3), np.uint8)
    with Image.open(path) as stored:
        image = stored.convert("RGB")
        if image.size != (size[1], size[0]):
            image = image.resize((size[1], size[0]), Image.Resampling.BILINEAR)
        return np.asarray(image)


class _DatasetWriter:
    """Rows, tasks and episodes as they come; the videos through their encoders."""

    def __init__(self, root: Path, settings: LeRobotSettings, size: tuple[int, int]):
        root.mkdir(parents=True, exist_ok=True)
        self.root, self.settings, self.size = root, settings, size
        self.videos = {key: CameraVideo(root, key, size, settings.fps, settings.video) for key in VIDEO_KEYS}
        self.rows: dict[str, list[Any]] = {key: [] for key in [*STEP_FEATURES, *DEFAULT_FEATURES]}
        self.tasks: dict[str, int] = {}
        self.episode_rows: list[dict[str, Any]] = []
        self.episode_tasks: list[str] = []
        self.episode_first = 0

    def add(self, run: ReplayRun, episode: ReplayEpisode, position: int) -> None:
        step = episode.steps[position]
        if position == 0:
            for video in self.videos.values():
                video.start_episode()
            self.episode_first, self.episode_tasks = len(self.rows["index"]), []
        camera = step.images.get("raw") or step.images.get("annotated")
        self.videos[CAMERA].add(_rgb(camera, self.size))
        self.videos[ANNOTATED].add(_rgb(step.images.get("annotated") or camera, self.size))
        self._row(episode, step, position)
        if position == len(episode.steps) - 1:
            self._end_episode(run, episode)

    def _row(self, episode: ReplayEpisode, step: ReplayStep, position: int) -> None:
        task = fields.task(episode, step)
        if task not in self.tasks:
            self.tasks[task] = len(self.tasks)
        if task not in self.episode_tasks:
            self.episode_tasks.append(task)
        last = position == len(episode.steps) - 1
        values = {
            "observation.state": list(fields.pose(step)), "action": list(fields.action(step)),
            "action.candidate": fields.candidate(step), "action.chooser": fields.chooser(step),
            "model.choice": fields.model_choice(step), "human.choice": fields.human_choice(step),
            "next.collided": fields.collided(step), "next.distance_to_goal": fields.distance_to_goal(step),
            "next.done": last, "next.success": last and fields.succeeded(episode),
            "timestamp": position / self.settings.fps, "frame_index": position,
            "episode_index": len(self.episode_rows), "index": len(self.rows["index"]),
            "task_index": self.tasks[task],
        }
        for key, value in values.items():
            self.rows[key].append(value)

    def _end_episode(self, run: ReplayRun, episode: ReplayEpisode) -> None:
        length = len(self.rows["index"]) - self.episode_first
        row: dict[str, Any] = {
            "episode_index": len(self.episode_rows), "tasks": list(self.episode_tasks), "length": length,
            "data/chunk_index": 0, "data/file_index": 0,
            "dataset_from_index": self.episode_first, "dataset_to_index": self.episode_first + length,
        }
        for key, video in self.videos.items():
            span = video.end_episode()
            row.update({f"videos/{key}/chunk_index": span.chunk_index, f"videos/{key}/file_index": span.file_index,
                        f"videos/{key}/from_timestamp": span.from_timestamp,
                        f"videos/{key}/to_timestamp": span.to_timestamp})
        row.update({"meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                    "source": f"{run.kind} run {run.path.name}: {episode.id}", "scene": episode.scene,
                    "method": episode.method, "backend": episode.backend, "outcome": episode.outcome_text()})
        self.episode_rows.append(row)

    def close(self) -> None:
        for video in self.videos.values():
            video.close()

    def finish(self, episodes: list[tuple[ReplayRun, ReplayEpisode]]) -> None:
        features = {**STEP_FEATURES, **DEFAULT_FEATURES,
                    **{key: video_feature(*self.size, self.settings.fps) for key in VIDEO_KEYS}}
        self._write_table(DATA_PATH.format(chunk_index=0, file_index=0), self._data_table())
        self._write_table(EPISODES_PATH.format(chunk_index=0, file_index=0), pa.Table.from_pylist(self.episode_rows))
        tasks = pa.table({"task_index": pa.array(list(self.tasks.values()), pa.int64()),
                          "__index_level_0__": pa.array(list(self.tasks), pa.string())})
        self._write_table(TASKS_PATH, tasks.replace_schema_metadata({"pandas": TASKS_PANDAS_METADATA}))
        info = info_json(self.settings.fps, features, len(self.episode_rows), len(self.rows["index"]), len(self.tasks))
        self._write_json(INFO_PATH, info)
        self._write_json(STATS_PATH, self._stats())
        (self.root / "README.md").write_text(dataset_card(episodes, info), encoding="utf-8")

    def _data_table(self) -> pa.Table:
        columns = {}
        for key, feature in {**STEP_FEATURES, **DEFAULT_FEATURES}.items():
            kind = {"float32": pa.float32(), "int64": pa.int64(), "bool": pa.bool_(), "string": pa.string()}[feature["dtype"]]
            size = feature["shape"][0]
            columns[key] = pa.array(self.rows[key], pa.list_(kind, size) if size > 1 else kind)
        return pa.table(columns)

    def _stats(self) -> dict[str, dict[str, list[float]]]:
        """min / max / mean / std / count of the numeric features (what LeRobot normalises with)."""
        stats: dict[str, dict[str, list[float]]] = {}
        for key, feature in {**STEP_FEATURES, **DEFAULT_FEATURES}.items():
            if feature["dtype"] not in ("float32", "int64", "bool"):
                continue
            values = np.asarray(self.rows[key], dtype=np.float64).reshape(len(self.rows[key]), -1)
            stats[key] = {"min": _finite(np.nanmin(values, axis=0)), "max": _finite(np.nanmax(values, axis=0)),
                          "mean": _finite(np.nanmean(values, axis=0)), "std": _finite(np.nanstd(values, axis=0)),
                          "count": [len(values)]}
        return stats

    def _write_table(self, relative: str, table: pa.Table) -> None:
        path = self.root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, path)

    def _write_json(self, relative: str, data: dict[str, Any]) -> None:
        path = self.root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(data, indent=2, allow_nan=False), encoding="utf-8")


def _finite(values: np.ndarray) -> list[float]:
    return [float(v) if math.isfinite(v) else 0.0 for v in np.atleast_1d(values)]


def dataset_card(episodes: list[tuple[ReplayRun, ReplayEpisode]], info: dict[str, Any]) -> str:
    """The README.md a dataset viewer shows: what produced every episode."""
    rows = "\n".join(f"| {index} | {_cell(run.kind)} `{_cell(run.path.name)}` | {_cell(episode.id)} | "
                     f"{_cell(episode.method)} | {_cell(episode.backend)} | {_cell(episode.scene)} | "
                     f"{len(episode.steps)} | {_cell(episode.outcome_text())} |"
                     for index, (run, episode) in enumerate(episodes))
    methods = sorted({episode.method for _, episode in episodes if episode.method})
    backends = sorted({episode.backend for _, episode in episodes if episode.backend})
    scenes = sorted({episode.scene for _, episode in episodes if episode.scene})
    return f"""---
tags:
- LeRobot
- vlmnav
configs:
- config_name: default
  data_files: data/*/*.parquet
---

# VLMnav episodes (LeRobot {info['codebase_version']})

Exported by `vlmnav-app export --format lerobot` from the VLMnav Console's runs: a simulated robot in
an indoor apartment (pybullet), driven by a vision-language model with the VLMnav method, by
people (suggest / blind modes) or by teleop. One frame per step, {info['fps']} frame(s) a second.

- method(s): {', '.join(_cell(m) for m in methods) or 'unknown'}
- backend(s): {', '.join(_cell(b) for b in backends) or 'unknown'}
- scene(s): {', '.join(_cell(s) for s in scenes) or 'unknown'}
- {info['total_episodes']} episode(s), {info['total_frames']} frame(s), {info['total_tasks']} task(s)

Per frame: `observation.images.camera` (the camera image), `observation.images.annotated` (what the
model saw: numbered candidate arrows, the executed one highlighted), `observation.state` = (x, y, yaw)
in metres and radians, `action` = the executed polar action (theta radians, r metres, stop 0/1),
`action.candidate` (the number executed, -1 none), `action.chooser` (model / human / teleop),
`model.choice` and `human.choice` (-1: none), `next.collided`, `next.distance_to_goal` (metres),
`next.done`, `next.success`. The task is the goal's text.

```python
from lerobot.datasets.lerobot_dataset import LeRobotDataset
dataset = LeRobotDataset("local/vlmnav", root="THIS_FOLDER")
```

| episode | run | id | method | backend | scene | steps | result |
|---|---|---|---|---|---|---|---|
{rows}
"""


def _cell(text: str) -> str:
    """Outside text in a Markdown table cell: one line, no cell breaks, no markup."""
    return " ".join(str(text).split()).replace("|", "/").replace("<", "&lt;").replace("`", "'")
