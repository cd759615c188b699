"""What a stored run is to its readers: steps grouped into episodes, images resolved to files.

`reader.py` reads the one run format into these; `legacy.py` reads the three layouts written
before it. Nothing here imports viser or runs a model.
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
    line: dict[str, Any]  # the whole stored line

    @property
    def subtask(self) -> int:
        return int(self.event.get("subtask", 0))

    @property
    def index(self) -> int:
        return int(self.event.get("index", 0))

    @property
    def extras(self) -> dict[str, Any]:
        """The front end's own fields: the envelope's "extras" (a legacy line: the line itself)."""
        extras = self.line.get("extras")
        return extras if isinstance(extras, dict) else self.line


@dataclass
class ReplayEpisode:
    id: str  # unique within the run ("ep_003", "20261218T..._ab12 #2", "episode")
    scene: str
    scene_digest: str
    goals: list[str]  # one label per subtask
    method: str
    backend: str  # as people read it: a label ("oracle (privileged, not a VLM)") or a name
    steps: list[ReplayStep]
    result: dict[str, Any] = field(default_factory=dict)  # the run's summary of the episode
    backend_name: str = ""  # the registry name ("oracle"); "" in runs that stored only a label

    @property
    def chooser(self) -> str:
        """What texts.model_words reads: the registry name when stored, else the label."""
        return self.backend_name or self.backend

    def outcome_text(self) -> str:
        """One line: success or failure and why (what the last frame of an export says)."""
        result = self.result
        if not result:
            return "no result recorded (the episode did not finish)"
        success = result.get("success")
        words = {True: "SUCCESS", False: "FAILURE", None: "success unknown"}
        verdict = words[bool(success) if isinstance(success, (bool, int, float)) else None]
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


# -- pieces ------------------------------------------------------------------------------------


def steps_by(path: Path, lines: list[dict[str, Any]], key) -> tuple[dict[str, list[ReplayStep]], int]:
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
        grouped.setdefault(name, []).append(ReplayStep(event, record, resolve_images(path, line.get("images")), line))
    return grouped, old


def resolve_images(path: Path, names: Any) -> dict[str, Path]:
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


def goal_labels(goal: dict[str, Any], rows: list[ReplayStep]) -> list[str]:
    text = goal.get("text") or goal.get("category") or ""
    return [str(text)] if text else goals_of(rows)


def goals_of(rows: list[ReplayStep]) -> list[str]:
    """One goal label per subtask, from the method's records."""
    labels: dict[int, str] = {}
    for step in rows:
        goal = (step.record or {}).get("goal")
        if isinstance(goal, dict):
            labels.setdefault(step.subtask, str(goal.get("label", "")))
    return [labels[k] for k in sorted(labels)] or [""]


def first_digest(rows: list[ReplayStep]) -> str:
    return str(rows[0].line.get("scene_digest") or "")


def as_dict(value: Any) -> dict[str, Any]:
    """A stored value that should be an object: itself, else {} (a damaged or hand-edited run)."""
    return value if isinstance(value, dict) else {}


def old_note(old: int) -> list[str]:
    return [f"{old} step line(s) hold no replay data (written before replay existed): not shown"] if old else []


def rows_of(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    return read_jsonl_objects(path).rows


def first_row(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as handle:
            return json.loads(handle.readline() or b"{}")
    except (OSError, ValueError):
        return {}


def read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        raise UserError(f"{path}: unreadable") from None
    return data if isinstance(data, dict) else {}
