"""Reading a stored run for replay: an `eval` run, an `episode` run or a console recording.

All three keep the same replay data per step (vlmnav_app/core/replay_log.py): the core's
StepEvent ("event"), the method's record ("record") and the images' names ("images"). This
module finds which kind a directory is, groups the steps into episodes and resolves every
image name to a file inside the directory (a name that points elsewhere or is missing is
dropped, and the viewer shows a placeholder). Nothing here imports viser or runs a model.

A step line without "event" was written before replay data existed: it is counted, not shown.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import UserError
from ..jsonl import read_jsonl_objects

KINDS = ("eval", "episode", "console")


@dataclass
class ReplayStep:
    event: dict[str, Any]
    record: dict[str, Any] | None
    images: dict[str, Path]  # kind ("annotated", "raw", "map") -> an existing file in the run
    line: dict[str, Any]  # the whole stored line (its tool's own fields)

    @property
    def subtask(self) -> int:
        return int(self.event.get("subtask", 0))

    @property
    def index(self) -> int:
        return int(self.event.get("index", 0))


@dataclass
class ReplayEpisode:
    id: str  # unique within the run ("ep_003", "20261218T..._ab12 #2", "episode")
    scene: str
    scene_digest: str
    goals: list[str]  # one label per subtask
    method: str
    backend: str
    steps: list[ReplayStep]
    result: dict[str, Any] = field(default_factory=dict)  # the run's summary of the episode

    def outcome_text(self) -> str:
        """One line: success or failure and why (what the last frame of an export says)."""
        result = self.result
        if not result:
            return "no result recorded (the episode did not finish)"
        success = result.get("success")
        words = {True: "SUCCESS", False: "FAILURE", None: "success unknown"}
        verdict = words.get(bool(success) if isinstance(success, (bool, int, float)) else None)
        if isinstance(success, float) and 0.0 < success < 1.0:
            verdict = f"success {success:.2f} of the subtasks"
        reason = result.get("end_reason") or result.get("outcome") or _eval_reason(result)
        spl = result.get("spl")
        parts = [verdict]
        if reason and str(reason).lower() != verdict.lower():  # a console's outcome "success" repeats SUCCESS
            parts.append(str(reason))
        if isinstance(spl, (int, float)):
            parts.append(f"SPL {spl:.2f}")
        return ", ".join(parts)


def _eval_reason(result: dict[str, Any]) -> str:
    """An eval record's ending in words: its error, else how its last subtask ended."""
    if result.get("status") not in (None, "ok"):
        return f"error: {result.get('error') or result.get('status')}"
    subtasks = result.get("subtasks") if isinstance(result.get("subtasks"), list) else []
    if subtasks and isinstance(subtasks[-1], dict):
        return "stop called" if subtasks[-1].get("stopped") else "step budget used up"
    return ""


@dataclass
class ReplayRun:
    path: Path
    kind: str  # one of KINDS
    episodes: list[ReplayEpisode]
    notes: list[str] = field(default_factory=list)  # what the viewer should say about the run
    settings: dict[str, Any] = field(default_factory=dict)

    def episode(self, episode_id: str) -> ReplayEpisode:
        for episode in self.episodes:
            if episode.id == episode_id:
                return episode
        known = ", ".join(e.id for e in self.episodes[:8]) + (" ..." if len(self.episodes) > 8 else "")
        raise UserError(f"{self.path}: no episode {episode_id!r} to replay (it has: {known or 'none'})")


def run_kind(path: Path) -> str:
    """Which tool wrote `path`, from its files."""
    if (path / "config.json").is_file() and (path / "episodes.jsonl").exists():
        return "eval"
    if (path / "decisions.jsonl").exists() or (path / "images").is_dir() and (path / "episodes.jsonl").exists():
        return "console"
    if (path / "steps.jsonl").is_file():
        first = _first_row(path / "steps.jsonl")
        if str(first.get("schema", "")).startswith("vlmnav-console-step"):
            return "console"
        return "episode"
    raise UserError(f"{path}: not a run to replay (no steps.jsonl, eval config.json or console recording)")


def open_run(path: str | Path) -> ReplayRun:
    """Read a run directory; a one-line UserError when it is none."""
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"{path}: not a directory")
    kind = run_kind(path)
    run = {"eval": _read_eval, "episode": _read_episode, "console": _read_console}[kind](path.resolve())
    if not run.episodes:
        run.notes.append("no episode with replay data in this run (written before replay existed, "
                         "or with --no-images and no steps)")
    return run


# -- the three kinds ---------------------------------------------------------------------------


def _read_eval(path: Path) -> ReplayRun:
    config = _read_json(path / "config.json")
    settings = config.get("settings") if isinstance(config.get("settings"), dict) else {}
    records = {r["episode_id"]: r for r in _rows(path / "episodes.jsonl") if isinstance(r.get("episode_id"), str)}
    steps, old = _steps_by(path, _rows(path / "steps.jsonl"), lambda line: line.get("episode_id"))
    episodes = []
    for episode_id, record in records.items():  # finished episodes only, in the order they ended
        rows = steps.get(episode_id, [])
        if not rows:
            continue
        episodes.append(ReplayEpisode(
            id=episode_id, scene=str(record.get("scene", "")), scene_digest=_digest(rows),
            goals=_goals(rows), method=str(settings.get("method", "")), backend=_eval_backend(settings),
            steps=rows, result=record,
        ))
    return ReplayRun(path, "eval", episodes, _old_note(old), settings)


def _read_episode(path: Path) -> ReplayRun:
    lines = _rows(path / "steps.jsonl")
    summary = next((line for line in reversed(lines) if line.get("type") == "episode"), {})
    metadata = summary.get("metadata") if isinstance(summary.get("metadata"), dict) else {}
    steps, old = _steps_by(path, [line for line in lines if line.get("type") == "step"], lambda line: "episode")
    rows = steps.get("episode", [])
    episodes = []
    if rows:
        goal = metadata.get("goal") if isinstance(metadata.get("goal"), dict) else {}
        episodes.append(ReplayEpisode(
            id="episode", scene=str(metadata.get("scene") or rows[0].line.get("scene", "")),
            scene_digest=_digest(rows), goals=_goal_labels(goal, rows),
            method=str(metadata.get("method", "")), backend=str(summary.get("backend") or metadata.get("vlm", "")),
            steps=rows, result=summary,
        ))
    stored = metadata.get("settings") if isinstance(metadata.get("settings"), dict) else {}
    settings = {**{k: v for k, v in metadata.items() if k not in ("settings", "traceback")}, **stored}
    return ReplayRun(path, "episode", episodes, _old_note(old), settings)


def _read_console(path: Path) -> ReplayRun:
    summaries = {(r.get("session"), r.get("episode")): r for r in _rows(path / "episodes.jsonl")}
    steps, old = _steps_by(path, _rows(path / "steps.jsonl"),
                           lambda line: f"{line.get('session')} #{line.get('episode')}"
                           if isinstance(line.get("session"), str) and isinstance(line.get("episode"), int) else None)
    episodes = []
    for key, rows in steps.items():
        first = rows[0].line
        summary = summaries.get((first.get("session"), first.get("episode")), {})
        goal = first.get("goal") if isinstance(first.get("goal"), dict) else {}
        episodes.append(ReplayEpisode(
            id=key, scene=str(first.get("scene_name") or first.get("scene", "")), scene_digest=_digest(rows),
            goals=_goal_labels(goal, rows),
            method=str(first.get("method", "")), backend=str(first.get("backend", "")), steps=rows,
            result=summary,
        ))
    notes = _old_note(old)
    if not episodes and (path / "decisions.jsonl").exists():
        notes.append("this recording holds decisions only (recorded before every step was kept): "
                     "nothing to replay")
    return ReplayRun(path, "console", episodes, notes)


# -- pieces ------------------------------------------------------------------------------------


def _steps_by(path: Path, lines: list[dict[str, Any]], key) -> tuple[dict[str, list[ReplayStep]], int]:
    """Replayable steps grouped by episode key, in stored order; and how many lines had no event."""
    grouped: dict[str, list[ReplayStep]] = {}
    old = 0
    for line in lines:
        event = line.get("event")
        name = key(line)
        if not isinstance(event, dict) or not isinstance(name, str):
            old += 1
            continue
        record = line.get("record") if isinstance(line.get("record"), dict) else None
        grouped.setdefault(name, []).append(ReplayStep(event, record, _images(path, line.get("images")), line))
    return grouped, old


def _images(path: Path, names: Any) -> dict[str, Path]:
    """Each named image that is a file inside the run (a copied or edited run may name others)."""
    if not isinstance(names, dict):
        return {}
    found = {}
    for kind, name in names.items():
        if not isinstance(kind, str) or not isinstance(name, str) or not name:
            continue
        file = (path / name).resolve()
        if path in file.parents and file.is_file():
            found[kind] = file
    return found


def _goal_labels(goal: dict[str, Any], rows: list[ReplayStep]) -> list[str]:
    text = goal.get("text") or goal.get("category") or ""
    return [str(text)] if text else _goals(rows)


def _goals(rows: list[ReplayStep]) -> list[str]:
    """One goal label per subtask, from the method's records."""
    labels: dict[int, str] = {}
    for step in rows:
        goal = (step.record or {}).get("goal")
        if isinstance(goal, dict):
            labels.setdefault(step.subtask, str(goal.get("label", "")))
    return [labels[k] for k in sorted(labels)] or [""]


def _digest(rows: list[ReplayStep]) -> str:
    return str(rows[0].line.get("scene_digest") or "")


def _eval_backend(settings: dict[str, Any]) -> str:
    vlm, model = settings.get("vlm", ""), settings.get("model", "")
    return f"{vlm} ({model})" if model else str(vlm)


def _old_note(old: int) -> list[str]:
    return [f"{old} step line(s) hold no replay data (written before replay existed): not shown"] if old else []


def _rows(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return read_jsonl_objects(path).rows


def _first_row(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as handle:
            return json.loads(handle.readline() or b"{}")
    except (OSError, ValueError):
        return {}


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        raise UserError(f"{path}: unreadable") from None
    return data if isinstance(data, dict) else {}
