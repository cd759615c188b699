"""The run directory: the one run format (core/run_format.py: run.json, steps.jsonl, episodes.jsonl
the source of truth, images/) plus config.json (the settings' fingerprint) and summary.json.

Durability rules, so that an interrupt (Ctrl-C, kill -9, a crash) never loses or mixes results:
- Every line is written with one `write` call on an O_APPEND descriptor. An episode's line is
  fsynced at once; its step lines (and replay images) are fsynced before it is written, once
  for the episode (`sync_file`, `ReplayImageWriter.sync`), not after each step.
- An episode counts as done only when its line is in episodes.jsonl. Its step lines are written
  before it, so after a crash steps.jsonl may hold steps of an unfinished episode: `open` drops
  them (and any partly written last line) before the run goes on.
- config.json holds the settings' fingerprint; opening a directory with a different fingerprint
  is refused.
- One run at a time: `open` takes an exclusive lock on the directory (fcntl.flock, held until
  the process ends or `close`). A second `eval` on the same --out is refused with one line instead
  of running every episode again and rewriting the other run's lines away. The kernel drops the
  lock of a killed process, so a kill -9 never leaves the directory locked.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable

from ..core.run_format import episode_line
from ..errors import UserError
from ..jsonl import dumps_line, read_jsonl_objects
from ..jsonsafe import json_safe

CONFIG = "config.json"
EPISODES = "episodes.jsonl"
STEPS = "steps.jsonl"
SUMMARY = "summary.json"


def append_lines(path: Path, lines: Iterable[str], sync: bool = True) -> None:
    """Append whole lines (one write per line), then fsync; with `sync=False` the caller fsyncs
    (`sync_file`) before anything that depends on them is written."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        for line in lines:
            os.write(fd, line.encode("utf-8"))
        if sync:
            os.fsync(fd)
    finally:
        os.close(fd)


def sync_file(path: Path) -> None:
    """fsync a file written earlier (nothing to do when it does not exist)."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    except FileNotFoundError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def read_lines(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Complete JSON-object lines of a file; a partly written (or garbled) line is skipped, a
    file that is no file to read (a directory, a device) is a one-line UserError."""
    return read_jsonl_objects(path).rows


def _rewrite(path: Path, records: list[dict[str, Any]]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", encoding="utf-8") as handle:
        handle.writelines(dumps_line(r) for r in records)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)


def lock_run_directory(path: Path) -> int:
    """An exclusive, non-blocking flock on the directory itself; returns its descriptor (keep
    it open: closing it releases the lock). Locking the directory, not a file in it, leaves
    the run's files exactly as they were."""
    import fcntl

    descriptor = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(descriptor)
        raise UserError(f"--out {path}: another eval is running in this directory; "
                        "wait for it to end, or use another --out") from None
    return descriptor


@dataclass
class RunDirectory:
    path: Path
    lock_descriptor: int | None = None

    @property
    def episodes_path(self) -> Path:
        return self.path / EPISODES

    @property
    def steps_path(self) -> Path:
        return self.path / STEPS

    @staticmethod
    def open(path: str | os.PathLike, config: dict[str, Any]) -> "RunDirectory":
        """Create or reopen a run directory for `config` (which holds a "fingerprint")."""
        run = RunDirectory(Path(path))
        if run.path.exists() and not run.path.is_dir():
            raise UserError(f"--out {run.path}: exists and is not a directory")
        run.path.mkdir(parents=True, exist_ok=True)
        run.lock_descriptor = lock_run_directory(run.path)  # before anything is read or rewritten
        try:
            run._open_locked(config)
        except BaseException:
            run.close()
            raise
        return run

    def close(self) -> None:
        """Release the lock (the run's files stay as they are)."""
        if self.lock_descriptor is not None:
            os.close(self.lock_descriptor)  # closing the descriptor releases the flock
            self.lock_descriptor = None

    def _open_locked(self, config: dict[str, Any]) -> None:
        config_path = self.path / CONFIG
        if config_path.exists():
            self._check_same_config(config_path, config)
        elif self.episodes_path.exists() and read_lines(self.episodes_path):
            raise UserError(f"{self.path}: holds episodes.jsonl but no config.json; use another --out")
        else:
            tmp = config_path.with_name(CONFIG + ".tmp")
            tmp.write_text(json.dumps(json_safe(config), indent=1, sort_keys=True) + "\n", encoding="utf-8")
            os.replace(tmp, config_path)
        self.drop_unfinished()

    def _check_same_config(self, config_path: Path, config: dict[str, Any]) -> None:
        try:
            stored = json.loads(config_path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError):  # ValueError: bad JSON or not UTF-8
            stored = None
        if not isinstance(stored, dict):
            raise UserError(f"{config_path}: unreadable; use another --out")
        if stored.get("fingerprint") == config.get("fingerprint"):
            return
        difference = _first_difference(stored.get("result_settings", {}), config.get("result_settings", {}))
        if difference is None and stored.get("episode_set_digest") != config.get("episode_set_digest"):
            difference = "the episode file's content"
        raise UserError(
            f"{self.path} holds a run with different settings ({difference or 'fingerprint'}); "
            "use another --out, or the same settings to resume"
        )

    def drop_unfinished(self) -> None:
        """Make both files consistent after an interrupt or a dead worker (no writer may be
        running): cut a partial last line, drop the steps of episodes without a record."""
        episodes = read_lines(self.episodes_path)
        if self.episodes_path.exists() and _has_partial_tail(self.episodes_path):
            _rewrite(self.episodes_path, episodes)
        done = {e["episode_id"] for e in episodes if _has_id(e)}
        if self.steps_path.exists():
            steps = read_lines(self.steps_path)
            kept = [s for s in steps if _has_id(s) and s["episode_id"] in done]
            if len(kept) != len(steps) or _has_partial_tail(self.steps_path):
                _rewrite(self.steps_path, kept)

    def finished(self) -> dict[str, dict[str, Any]]:
        """episode_id -> its record (the last one, should an id appear twice)."""
        return {r["episode_id"]: r for r in read_lines(self.episodes_path) if _has_id(r)}

    def drop_episodes(self, episode_ids: set[str]) -> None:
        """Forget these episodes (to rerun failed ones): their records and steps."""
        _rewrite(self.episodes_path, [r for r in read_lines(self.episodes_path) if _has_id(r) and r["episode_id"] not in episode_ids])
        _rewrite(self.steps_path, [r for r in read_lines(self.steps_path) if _has_id(r) and r["episode_id"] not in episode_ids])

    def append_steps(self, steps: list[dict[str, Any]]) -> None:
        if steps:
            append_lines(self.steps_path, [dumps_line(s) for s in steps])

    def append_episode(self, record: dict[str, Any]) -> None:
        append_lines(self.episodes_path, [dumps_line(episode_line(record["episode_id"], record))])

    def write_json(self, name: str, data: dict[str, Any]) -> Path:
        path = self.path / name
        tmp = path.with_name(name + ".tmp")
        tmp.write_text(json.dumps(json_safe(data), indent=1) + "\n", encoding="utf-8")
        os.replace(tmp, path)
        return path


def _has_id(record: dict[str, Any]) -> bool:
    """A line of a damaged file may carry a list or a number as its id: it names no episode."""
    return isinstance(record.get("episode_id"), str)


def _has_partial_tail(path: Path) -> bool:
    size = path.stat().st_size
    if size == 0:
        return False
    with path.open("rb") as handle:
        handle.seek(size - 1)
        return handle.read(1) != b"\n"


def _first_difference(old: dict[str, Any], new: dict[str, Any]) -> str | None:
    for key in sorted(set(old) | set(new)):
        if old.get(key) != new.get(key):
            return f"{key}: {old.get(key)!r} before, {new.get(key)!r} now"
    return None
