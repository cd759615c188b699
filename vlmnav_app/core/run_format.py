"""The one run format, written by `episode`, `eval` and the console recorder alike.

A run directory holds:

    run.json        the manifest: {"schema": "vlmnav-run/1", "front_end": "episode" | "eval" |
                    "console", "created": ISO time, "method": registry name, "backend": registry
                    name, "backend_label": how people read it, "settings": the run's settings}
    steps.jsonl     one line per step, the core's StepEvent in a small envelope:
                    {"schema": "vlmnav-step/1", "episode_id": str, "event": StepEvent.to_json()
                     without its record, "record": the method's StepRecord dict (null: a teleop
                     move), "measures": the subtask's measures after the step, "images":
                     {"annotated" | "raw" | "map": "images/...jpg"}, "scene": name,
                     "scene_digest": the scene's content digest, "extras": the front end's own
                     (a console's mode, session and episode number, a study's participant)}
    episodes.jsonl  one line per finished episode: {"schema": "vlmnav-run-episode/1",
                    "episode_id": str, ...the front end's summary (eval's record, the episode
                    command's result, a console's outcome)}
    images/         the replay JPEGs the step lines name (core/replay_log.py writes them)

Front ends keep files of their own beside these (eval: config.json with the settings'
fingerprint and summary.json; the console: decisions.jsonl). Nothing in a step line is stored
twice: what the event holds is not repeated outside it. Runs written before this format (three
layouts) are read by replay/legacy.py.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any, Mapping

from ..errors import UserError
from ..jsonsafe import json_safe
from .events import StepEvent

RUN_FILE = "run.json"
STEPS_FILE = "steps.jsonl"
EPISODES_FILE = "episodes.jsonl"
IMAGES_DIR = "images"
RUN_SCHEMA = "vlmnav-run/1"
STEP_SCHEMA = "vlmnav-step/1"
EPISODE_SCHEMA = "vlmnav-run-episode/1"
FRONT_ENDS = ("episode", "eval", "console")


def manifest(front_end: str, *, method: str, backend: str, backend_label: str,
             settings: Mapping[str, Any] | None = None, **more: Any) -> dict[str, Any]:
    """The manifest of a new run. `backend` is the registry name ("oracle"), so a reader asks
    the registry what it is (privileged or a VLM) instead of parsing its label."""
    if front_end not in FRONT_ENDS:
        raise ValueError(f"front_end: expected one of {FRONT_ENDS}, got {front_end!r}")
    return {"schema": RUN_SCHEMA, "front_end": front_end,
            "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            "method": method, "backend": backend, "backend_label": backend_label,
            "settings": dict(settings or {}), **more}


def write_manifest(directory: Path | str, data: Mapping[str, Any]) -> Path:
    """Write run.json whole (a temporary file, then a rename). A directory that already holds a
    manifest keeps it (a console recording is appended to by session after session)."""
    path = Path(directory) / RUN_FILE
    if path.exists():
        return path
    temporary = path.with_name(RUN_FILE + ".part")
    try:
        with open(temporary, "w", encoding="utf-8") as handle:
            handle.write(json.dumps(json_safe(dict(data)), indent=1, sort_keys=True) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(temporary, path)
    except OSError as error:
        raise UserError(f"cannot write {path} ({error.strerror or type(error).__name__})") from None
    return path


def read_manifest(directory: Path | str) -> dict[str, Any] | None:
    """The run's manifest; None when the directory has none (a run of an older layout)."""
    path = Path(directory) / RUN_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_bytes()[:1_000_000])
    except (OSError, ValueError, RecursionError):
        raise UserError(f"{path}: unreadable (not the JSON of a run manifest)") from None
    if not isinstance(data, dict) or data.get("schema") != RUN_SCHEMA:
        raise UserError(f"{path}: not a run manifest (schema {RUN_SCHEMA!r} expected)")
    return data


def step_line(episode_id: str, event: StepEvent, measures: Mapping[str, Any], images: Mapping[str, str],
              scene: tuple[str, str] = ("", ""), extras: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """One steps.jsonl line (see the module docstring)."""
    return {"schema": STEP_SCHEMA, "episode_id": episode_id, "event": event.to_json(with_record=False),
            "record": event.record, "measures": dict(measures), "images": dict(images),
            "scene": scene[0], "scene_digest": scene[1], "extras": dict(extras or {})}


def episode_line(episode_id: str, summary: Mapping[str, Any]) -> dict[str, Any]:
    """One episodes.jsonl line: the front end's summary of a finished episode, keyed like its steps."""
    return {"schema": EPISODE_SCHEMA, "episode_id": episode_id, **summary}
