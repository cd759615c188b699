"""Reading a stored run for replay: the one run format (core/run_format.py), whoever wrote it.

`episode`, `eval` and the console recorder write the same files (run.json, steps.jsonl of the
core's StepEvent in its envelope, episodes.jsonl, images/); this module groups the steps into
episodes by their `episode_id`, joins each with its summary line and resolves every image name
to a file inside the directory (a name that points elsewhere or is missing is dropped, and the
viewer shows a placeholder). A directory without run.json was written before the format:
`legacy.py` reads its three layouts. Nothing here imports viser or runs a model.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..core.run_format import EPISODES_FILE, STEPS_FILE, read_manifest
from ..errors import UserError
from .legacy import legacy_kind, read_legacy
from .run_data import (
    KINDS,
    ReplayEpisode,
    ReplayRun,
    ReplayStep,
    as_dict,
    first_digest,
    goal_labels,
    goals_of,
    old_note,
    rows_of,
    steps_by,
)

__all__ = ["KINDS", "ReplayEpisode", "ReplayRun", "ReplayStep", "open_run", "run_kind"]


def run_kind(path: Path) -> str:
    """Which front end wrote `path`: its manifest's, else the legacy layout's."""
    manifest = read_manifest(path)
    if manifest is not None:
        return str(manifest.get("front_end") or "")
    return legacy_kind(path)


def open_run(path: str | Path) -> ReplayRun:
    """Read a run directory; a one-line UserError when it is none."""
    path = Path(path)
    if not path.is_dir():
        raise UserError(f"{path}: not a directory")
    manifest = read_manifest(path)
    if manifest is not None:
        run = _read_run(path.resolve(), manifest)
    else:
        run = read_legacy(path.resolve(), legacy_kind(path))
    if not run.episodes:
        run.notes.append("no episode with replay data in this run (written before replay existed, "
                         "or with --no-images and no steps)")
    return run


def _read_run(path: Path, manifest: dict[str, Any]) -> ReplayRun:
    kind = str(manifest.get("front_end") or "")
    if kind not in KINDS:
        raise UserError(f"{path}: a run manifest from an unknown front end {kind!r}")
    summaries = {r["episode_id"]: r for r in rows_of(path / EPISODES_FILE) if isinstance(r.get("episode_id"), str)}
    steps, old = steps_by(path, rows_of(path / STEPS_FILE),
                          lambda line: line.get("episode_id") if isinstance(line.get("episode_id"), str) else None)
    # Finished episodes in the order they ended, then any without a summary (a console episode
    # still open, a run killed mid-episode) in the order they began.
    order = [i for i in summaries if i in steps] + [i for i in steps if i not in summaries]
    episodes = [_episode(i, steps[i], summaries.get(i, {}), manifest) for i in order]
    return ReplayRun(path, kind, episodes, old_note(old), dict(as_dict(manifest.get("settings"))))


def _episode(episode_id: str, rows: list[ReplayStep], summary: dict[str, Any], manifest: dict[str, Any]) -> ReplayEpisode:
    """One episode: its own names (a console's extras) before the run's (the manifest)."""
    extras = rows[0].extras

    def named(key: str) -> str:
        return str(extras.get(key) or manifest.get(key) or "")

    goal = extras.get("goal") or manifest.get("goal")
    return ReplayEpisode(
        id=episode_id, scene=str(rows[0].line.get("scene") or summary.get("scene") or manifest.get("scene") or ""),
        scene_digest=first_digest(rows),
        goals=goal_labels(goal, rows) if isinstance(goal, dict) else goals_of(rows),
        method=named("method"), backend=named("backend_label") or named("backend"), steps=rows,
        result=summary, backend_name=named("backend"),
    )
