"""`EpisodeWorker`: the episodes of one set, run in one process (the runner's own, a worker
process of `--workers`, or a Ray actor of `--executor ray`), each episode's steps streamed to
steps.jsonl or handed to a sink; `crash_record`, the record of an episode whose worker died."""

from __future__ import annotations

import os
import threading
from pathlib import Path
from typing import Any

from ..core.replay_log import StepReplayLog
from .cpu_turns import CpuTurns
from .episode_io import load_episode_set
from .episode_loop import failed_subtasks, run_episode
from .episode_set import EpisodeSet
from .resources import WorkerResources
from .settings import EvalSettings
from ..jsonl import dumps_line
from .store import append_lines, sync_file


class EpisodeWorker:
    """Runs episodes of one set in one process and streams their steps to steps.jsonl."""

    def __init__(self, settings: EvalSettings, episode_file: Path, steps_path: Path | None,
                 replay_dir: Path | None = None):
        self.settings = settings
        self.episode_set = load_episode_set(episode_file)
        self.by_id = {e.id: (i, e) for i, e in enumerate(self.episode_set.episodes)}
        self.resources = WorkerResources(settings, episode_file.parent)
        self.steps_path = steps_path
        # The step images go beside steps.jsonl, or (a Ray actor: no run directory here) into
        # `replay_dir`, from where the actor hands them back with the episode.
        directory = replay_dir if replay_dir is not None else steps_path.parent if steps_path is not None else None
        if directory is None:
            raise ValueError("an EpisodeWorker writes its steps to steps_path or its images to replay_dir")
        self.replay = StepReplayLog(directory, images=settings.replay_images)
        if self.replay.images is not None:
            self.replay.images.defer_sync()  # fsynced with the steps, before the episode's line (`run`)
        self.parent = os.getppid()
        # Episodes in flight in threads work in turns (cpu_turns.py); one at a time holds its
        # turn unchallenged.
        self.turns = CpuTurns()

        # Episodes in flight in threads (--concurrency) write through this gate: once the runner
        # closes it (Ctrl-C) no step line is written any more, so the run directory can be made
        # consistent while the threads still wait for their model calls.
        self._gate = threading.Lock()
        self._closed = False

    def _write_steps(self, steps: list[dict[str, Any]], in_subprocess: bool) -> None:
        if in_subprocess and os.getppid() != self.parent:
            os._exit(0)  # the runner died (kill -9): stop before writing into a resumed run
        with self._gate:
            if self._closed:
                raise Cancelled()
            assert self.steps_path is not None  # a worker without one is given a sink (run)
            append_lines(self.steps_path, [dumps_line(s) for s in steps], sync=False)  # see `run`

    def close_gate(self) -> None:
        with self._gate:
            self._closed = True

    def run(self, episode_id: str, in_subprocess: bool = False, sink=None) -> dict[str, Any]:
        """Run one episode; its step lines go to steps.jsonl, or to `sink` (a list's extend)
        where the runner writes them itself (a Ray actor on another machine)."""
        index, episode = self.by_id[episode_id]
        on_steps = sink or (lambda steps: self._write_steps(steps, in_subprocess))
        record = run_episode(episode, index, self.settings, self.resources, on_steps, self.replay, self.turns)
        self.sync()
        return record

    def sync(self) -> None:
        """Make the steps and images written so far durable: before an episode's line is
        written, its steps and images are (an fsync a step cost about twice the CPU)."""
        if self.replay.images is not None:
            self.replay.images.sync()
        if self.steps_path is not None:
            sync_file(self.steps_path)


class Cancelled(BaseException):
    """Ends an episode thread after Ctrl-C (a BaseException: never recorded as a failure)."""


def crash_record(episode_set: EpisodeSet, episode_id: str, message: str) -> dict[str, Any]:
    index, episode = next((i, e) for i, e in enumerate(episode_set.episodes) if e.id == episode_id)
    return {"episode_id": episode_id, "index": index, "scene": episode.scene, "status": "error", "error": message,
            "success": 0.0, "spl": 0.0, "subtasks": failed_subtasks(episode), "steps": 0, "wall_time_s": 0.0}
