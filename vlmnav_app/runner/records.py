"""The files one headless episode leaves behind: the one run format (core/run_format.py).

    run.json        the manifest (front end "episode", method, backend, settings, goal, seed, start)
    steps.jsonl     one line per step (the core's StepEvent in its envelope); each line is
                    flushed and fsync'ed as it is written, so a crash or a kill loses at most the
                    step in flight
    episodes.jsonl  the episode's summary line (episode id "episode"), written when it ends
    images/         s0000_annotated.jpg (the view the model saw at step 0, the executed arrow
                    highlighted), s0000_raw.jpg (the camera image), s0000_map.jpg (the explored
                    map): the replay data (core/replay_log.py), written before the line that
                    names them; `--no-images` writes none
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Mapping

from ..core.run_format import EPISODES_FILE, RUN_FILE, STEPS_FILE, write_manifest
from ..errors import UserError
from ..jsonl import dumps_line


def check_out_dir(out_dir: str | os.PathLike) -> None:
    """Fail early (before anything is built) when `out_dir` already holds a run."""
    for name in (STEPS_FILE, RUN_FILE, EPISODES_FILE):
        path = Path(out_dir) / name
        if path.exists() and path.stat().st_size > 0:
            raise UserError(f"{path} already exists: choose another --out (nothing is overwritten)")
    if Path(out_dir).exists() and not Path(out_dir).is_dir():
        raise UserError(f"--out {out_dir} is a file, not a directory")


class EpisodeWriter:
    """Writes one episode's manifest, step lines and summary line to one directory."""

    def __init__(self, out_dir: str | os.PathLike):
        self.dir = Path(out_dir)
        check_out_dir(self.dir)
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise UserError(f"cannot create the output directory {self.dir}: {error.strerror}") from None
        self.steps_path = self.dir / STEPS_FILE
        self.episodes_path = self.dir / EPISODES_FILE
        self._file = open(self.steps_path, "a", encoding="utf-8")

    def write_manifest(self, manifest: Mapping[str, Any]) -> None:
        write_manifest(self.dir, manifest)

    def write_line(self, record: Mapping[str, Any]) -> None:
        """One step line, flushed and fsync'ed."""
        _write_synced(self._file, record)

    def write_episode(self, record: Mapping[str, Any]) -> None:
        with open(self.episodes_path, "a", encoding="utf-8") as handle:
            _write_synced(handle, record)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> "EpisodeWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _write_synced(handle, record: Mapping[str, Any]) -> None:
    handle.write(dumps_line(dict(record)))
    handle.flush()
    os.fsync(handle.fileno())


def read_steps(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Every complete line of a steps (or episodes) file (a torn last line is skipped)."""
    lines = []
    with open(path, encoding="utf-8") as file:
        for line in file:
            if line.endswith("\n"):
                lines.append(json.loads(line))
    return lines
