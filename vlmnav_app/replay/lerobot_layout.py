"""The LeRobot v3.0 dataset layout, as LeRobot's own code defines it (lerobot/datasets/utils.py
and lerobot_dataset.py, codebase "v3.0"): the path templates, the default per-frame features,
the info.json skeleton and the features this product's frames carry. Only constants and small
pure functions: export_lerobot.py writes them.
"""

from __future__ import annotations

import json
from typing import Any

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000  # files per chunk folder
DATA_FILES_SIZE_MB = 100  # a data file is closed past this (ours hold no images: one file is plenty)
VIDEO_FILES_SIZE_MB = 200  # a video file is closed past this, at an episode's end

INFO_PATH = "meta/info.json"
STATS_PATH = "meta/stats.json"
TASKS_PATH = "meta/tasks.parquet"
CHUNK_FILE = "chunk-{chunk_index:03d}/file-{file_index:03d}"
EPISODES_PATH = "meta/episodes/" + CHUNK_FILE + ".parquet"
DATA_PATH = "data/" + CHUNK_FILE + ".parquet"
VIDEO_PATH = "videos/{video_key}/" + CHUNK_FILE + ".mp4"

CAMERA = "observation.images.camera"  # the raw camera image
ANNOTATED = "observation.images.annotated"  # what the VLM saw: the numbered arrows, the executed one highlighted
VIDEO_KEYS = (CAMERA, ANNOTATED)

# Every LeRobot frame has these (LeRobot's DEFAULT_FEATURES).
DEFAULT_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}

# One frame per step: what the agent saw, where it was, what was executed and who chose it.
STEP_FEATURES: dict[str, dict[str, Any]] = {
    "observation.state": {"dtype": "float32", "shape": [3], "names": ["x", "y", "yaw"]},
    "action": {"dtype": "float32", "shape": [3], "names": ["theta", "r", "stop"]},
    "action.candidate": {"dtype": "int64", "shape": [1], "names": None},  # the number executed; -1: none
    "action.chooser": {"dtype": "string", "shape": [1], "names": None},  # "model" | "human" | "teleop"
    "model.choice": {"dtype": "int64", "shape": [1], "names": None},  # the model's number; -1: not asked
    "human.choice": {"dtype": "int64", "shape": [1], "names": None},  # a human's number; -1: none
    "next.collided": {"dtype": "bool", "shape": [1], "names": None},
    "next.distance_to_goal": {"dtype": "float32", "shape": [1], "names": None},  # metres; NaN: unknown
    "next.done": {"dtype": "bool", "shape": [1], "names": None},  # the episode's last frame
    "next.success": {"dtype": "bool", "shape": [1], "names": None},  # on the last frame: the episode's success
}

# pandas' own description of a frame indexed by the task strings (what `DataFrame.to_parquet`
# writes): LeRobot reads meta/tasks.parquet with pandas and takes each task's text from the index.
TASKS_PANDAS_METADATA = json.dumps({
    "index_columns": ["__index_level_0__"],
    "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                        "metadata": {"encoding": "UTF-8"}}],
    "columns": [{"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
                 "metadata": None},
                {"name": None, "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object",
                 "metadata": None}],
    "attributes": {}, "creator": {"library": "pyarrow"}, "pandas_version": "2.2.0",
})


def video_feature(height: int, width: int, fps: int) -> dict[str, Any]:
    """A camera's feature, with the video "info" LeRobot reads from the first file (get_video_info)."""
    return {
        "dtype": "video", "shape": [height, width, 3], "names": ["height", "width", "channels"],
        "info": {"video.height": height, "video.width": width, "video.codec": "h264", "video.pix_fmt": "yuv420p",
                 "video.is_depth_map": False, "video.fps": fps, "video.channels": 3, "has_audio": False},
    }


def info_json(fps: int, features: dict[str, Any], episodes: int, frames: int, tasks: int) -> dict[str, Any]:
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "vlmnav-sim",
        "total_episodes": episodes,
        "total_frames": frames,
        "total_tasks": tasks,
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILES_SIZE_MB,
        "video_files_size_in_mb": VIDEO_FILES_SIZE_MB,
        "fps": fps,
        "splits": {"train": f"0:{episodes}"},
        "data_path": DATA_PATH,
        "video_path": VIDEO_PATH,
        "features": features,
    }


def next_file(chunk_index: int, file_index: int) -> tuple[int, int]:
    """The file after (chunk, file): CHUNKS_SIZE files to a chunk (LeRobot's update_chunk_file_indices)."""
    return (chunk_index + 1, 0) if file_index == CHUNKS_SIZE - 1 else (chunk_index, file_index + 1)
