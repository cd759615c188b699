"""Runs written before the one run format (core/run_format.py): three layouts, read for runs
already on disk.

- `eval` (config.json + episodes.jsonl): flat step lines with "episode_id" plus the replay's
  "event", "record", "images" and "scene_digest";
- `episode` (steps.jsonl only): flat step lines ("type": "step") and a last summary line
  ("type": "episode") with the run's metadata;
- a console recording (episodes.jsonl, decisions.jsonl, images/): step lines keyed by
  "session" and "episode" (schema "vlmnav-console-step/1") with the console's fields flat.

A step line without "event" was written before replay data existed: it is counted, not shown.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import UserError
from .run_data import (
    ReplayEpisode,
    ReplayRun,
    as_dict,
    first_digest,
    first_row,
    goal_labels,
    goals_of,
    old_note,
    read_json,
    rows_of,
    steps_by,
)


def legacy_kind(path: Path) -> str:
    """Which tool wrote `path`, from its files."""
    if (path / "config.json").is_file() and (path / "episodes.jsonl").exists():
        return "eval"
    if (path / "decisions.jsonl").exists() or (path / "images").is_dir() and (path / "episodes.jsonl").exists():
        return "console"
    if (path / "steps.jsonl").is_file():
        first = first_row(path / "steps.jsonl")
        if str(first.get("schema", "")).startswith("vlmnav-console-step"):
            return "console"
        return "episode"
    raise UserError(f"{path}: not a run to replay (no run.json, steps.jsonl, eval config.json or console recording)")


def read_legacy(path: Path, kind: str) -> ReplayRun:
    return {"eval": _read_eval, "episode": _read_episode, "console": _read_console}[kind](path)


def _read_eval(path: Path) -> ReplayRun:
    config = read_json(path / "config.json")
    settings = as_dict(config.get("settings"))
    records = {r["episode_id"]: r for r in rows_of(path / "episodes.jsonl") if isinstance(r.get("episode_id"), str)}
    steps, old = steps_by(path, rows_of(path / "steps.jsonl"), lambda line: line.get("episode_id"))
    episodes = []
    for episode_id, record in records.items():  # finished episodes only, in the order they ended
        rows = steps.get(episode_id, [])
        if not rows:
            continue
        episodes.append(ReplayEpisode(
            id=episode_id, scene=str(record.get("scene", "")), scene_digest=first_digest(rows),
            goals=goals_of(rows), method=str(settings.get("method", "")), backend=_eval_backend(settings),
            steps=rows, result=record, backend_name=str(settings.get("vlm", "")),
        ))
    return ReplayRun(path, "eval", episodes, old_note(old), settings)


def _read_episode(path: Path) -> ReplayRun:
    lines = rows_of(path / "steps.jsonl")
    summary: dict[str, Any] = next((line for line in reversed(lines) if line.get("type") == "episode"), {})
    metadata = as_dict(summary.get("metadata"))
    steps, old = steps_by(path, [line for line in lines if line.get("type") == "step"], lambda line: "episode")
    rows = steps.get("episode", [])
    episodes = []
    if rows:
        goal = as_dict(metadata.get("goal"))
        episodes.append(ReplayEpisode(
            id="episode", scene=str(metadata.get("scene") or rows[0].line.get("scene", "")),
            scene_digest=first_digest(rows), goals=goal_labels(goal, rows),
            method=str(metadata.get("method", "")), backend=str(summary.get("backend") or metadata.get("vlm", "")),
            steps=rows, result=summary, backend_name=str(metadata.get("vlm", "")),
        ))
    stored = as_dict(metadata.get("settings"))
    settings = {**{k: v for k, v in metadata.items() if k not in ("settings", "traceback")}, **stored}
    return ReplayRun(path, "episode", episodes, old_note(old), settings)


def _read_console(path: Path) -> ReplayRun:
    summaries = {(r.get("session"), r.get("episode")): r for r in rows_of(path / "episodes.jsonl")}
    steps, old = steps_by(path, rows_of(path / "steps.jsonl"),
                           lambda line: f"{line.get('session')} #{line.get('episode')}"
                           if isinstance(line.get("session"), str) and isinstance(line.get("episode"), int) else None)
    episodes = []
    for key, rows in steps.items():
        first = rows[0].line
        summary = summaries.get((first.get("session"), first.get("episode")), {})
        goal = as_dict(first.get("goal"))
        episodes.append(ReplayEpisode(
            id=key, scene=str(first.get("scene_name") or first.get("scene", "")), scene_digest=first_digest(rows),
            goals=goal_labels(goal, rows),
            method=str(first.get("method", "")), backend=str(first.get("backend", "")), steps=rows,
            result=summary, backend_name=str(first.get("backend", "")),
        ))
    notes = old_note(old)
    if not episodes and (path / "decisions.jsonl").exists():
        notes.append("this recording holds decisions only (recorded before every step was kept): "
                     "nothing to replay")
    return ReplayRun(path, "console", episodes, notes)


def _eval_backend(settings: dict[str, Any]) -> str:
    vlm, model = settings.get("vlm", ""), settings.get("model", "")
    return f"{vlm} ({model})" if model else str(vlm)
