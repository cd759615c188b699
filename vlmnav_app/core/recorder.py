"""Recording of human-vs-VLM decisions: JSON lines plus JPEG images in one directory.

The run format's writer for interactive sessions: the console (console/) and a study
(studies/) both record through it, and `vlmnav-app report` and a study's report read what it
wrote (`read_jsonl`, `decision_is_well_formed`). It is here on the core's floor, not in web/,
because all it imports is the core's run format and replay log, errors and jsonl: nothing of a
browser, so a headless front end could record the same way.

Layout of a record directory (documented in docs/CONSOLE.md, "Recording format"): the one run
format (vlmnav_app/core/run_format.py) that `episode` and `eval` write too, plus decisions.jsonl:

    run.json          the manifest (front end "console"; each episode names its own method and
                      backend, in its lines' extras and its episodes.jsonl line)
    steps.jsonl       one line per step of every recorded episode (whoever chose it): the core's
                      StepEvent in its envelope, episode id "<session> #<n>", the console's
                      extras (session, episode, mode, goal, method, backend, ...), what
                      `vlmnav-app replay` plays back
    decisions.jsonl   one line per step where both a human and the VLM chose
    episodes.jsonl    one line per finished (or abandoned) episode
    images/           <session>_e<episode>_n<seq>_{annotated,raw,map}.jpg (a step's, shared with its
                      decision line), <session>_e<episode>_s<step>_{annotated,raw}.jpg (a
                      decision's when no step line was written)

Every line is appended, flushed and fsync'ed before the step returns, and images are written
(to a temporary name, then renamed) before the line that names them, so a crash or kill loses
at most the step in flight. A write that fails (a full disk, an I/O error) raises
`RecordingError` after undoing itself: the line's bytes are cut off again (the file is truncated
to where it was) and a half-written image is removed, so a line counted as written is always
whole, and the next line never glues onto a torn one. File names are generated here from counters and never from
anything a user typed or uploaded; every path is checked to stay inside the directory.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import threading
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from vlmnav_app.core.replay_log import ReplayImageWriter, StepReplayLog
from vlmnav_app.core.run_format import EPISODES_FILE, IMAGES_DIR, STEPS_FILE, episode_line, manifest, write_manifest
from vlmnav_app.errors import UserError
from vlmnav_app.jsonl import dumps_line, read_jsonl_objects

DECISIONS_FILE = "decisions.jsonl"
SCHEMA = "vlmnav-console-decision/1"


class RecordingError(UserError):
    """A decision or episode line could not be written (the disk is full, say); nothing half
    written is left behind. The message is one line for the user."""


def _write_failure(what: str, error: OSError) -> RecordingError:
    reason = error.strerror or type(error).__name__
    return RecordingError(f"cannot write {what} ({reason})")


def new_session_id() -> str:
    """A sortable, collision-resistant id: UTC time plus 4 random hex digits."""
    return time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + "_" + secrets.token_hex(2)


class Recorder:
    """Appends decisions and episode summaries to a record directory. Thread-safe."""

    def __init__(self, directory: Path | str, session_id: str | None = None, jpeg_quality: int = 90):
        self.directory = Path(directory).resolve()
        self.session_id = session_id or new_session_id()
        self.jpeg_quality = jpeg_quality
        self._lock = threading.Lock()
        try:
            (self.directory / IMAGES_DIR).mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise UserError(f"cannot create record directory {self.directory}: {error.strerror}") from None
        if not os.access(self.directory, os.W_OK):
            raise UserError(f"record directory {self.directory} is not writable")
        self.decisions_written = 0
        self.steps_written = 0
        self._replay = StepReplayLog(self.directory, jpeg_quality=jpeg_quality)  # the writer eval and episode use
        images = self._replay.images
        assert images is not None  # a log given a directory (and images) writes them
        self._images: ReplayImageWriter = images
        write_manifest(self.directory, manifest("console", method="", backend="", backend_label=""))
        self._checked_tails: set[str] = set()  # files whose last byte was checked for a torn line

    # -- paths -----------------------------------------------------------------------------

    def _inside(self, relative: str) -> Path:
        """The absolute path of a generated relative name, refusing anything that escapes."""
        return self._images.inside(relative)

    def image_name(self, episode: int, step: int | None, kind: str) -> str:
        if not kind.isalnum():
            raise ValueError(f"bad image kind {kind!r}")
        step_part = "" if step is None else f"_s{int(step):04d}"
        return f"{IMAGES_DIR}/{self.session_id}_e{int(episode):04d}{step_part}_{kind}.jpg"

    # -- writing ---------------------------------------------------------------------------

    def write_image(self, name: str, image: np.ndarray) -> str:
        """Write `image` as JPEG under the generated relative `name`; returns `name`."""
        try:
            return self._images.write_one(name, image)
        except OSError as error:
            raise _write_failure("an image", error) from None  # its long generated name would not fit the status line

    def episode_id(self, episode: int) -> str:
        """The run format's episode id of this session's episode number `episode`."""
        return f"{self.session_id} #{int(episode)}"

    def record_step(self, env: Any, result: Any, episode: int, extras: Mapping[str, Any]) -> dict[str, str]:
        """Write the step's replay images, then one steps.jsonl line (every step, whoever chose:
        what a replay plays back). Returns the images' names (a decision line reuses them)."""
        with self._lock:
            prefix = f"{self.session_id}_e{int(episode):04d}_n{self.steps_written:05d}"  # teleop repeats an index
            extras = {"session": self.session_id, "episode": int(episode), **extras}
            try:
                line = self._replay.step_line(env, result, self.episode_id(episode), prefix, extras)
            except OSError as error:
                raise _write_failure("an image", error) from None
            try:
                self._append(STEPS_FILE, line)
            except RecordingError:
                self._images.remove(line["images"])  # no line names them: give their space back
                raise
            self.steps_written += 1
            return line["images"]

    def record_decision(
        self,
        decision: Mapping[str, Any],
        episode: int,
        step: int,
        images: Mapping[str, np.ndarray],
        written_images: Mapping[str, str] | None = None,
    ) -> dict[str, Any]:
        """Write the images (annotated, raw, ...) then append one decision line. `written_images`:
        the step line's images, named instead of writing the same view twice."""
        with self._lock:
            written = {} if written_images else {
                kind: self.write_image(self.image_name(episode, step, kind), image)
                for kind, image in images.items()
                if image is not None
            }
            line = {"schema": SCHEMA, "session": self.session_id, "episode": episode, "step": step}
            line.update(decision)
            line["images"] = {**written, **(written_images or {})}
            try:
                self._append(DECISIONS_FILE, line)
            except RecordingError:
                for name in written.values():  # no line names them: give their space back
                    with contextlib.suppress(OSError):
                        self._inside(name).unlink()
                raise
            self.decisions_written += 1
            return line

    def record_episode(self, summary: Mapping[str, Any]) -> None:
        """`summary` holds the session's episode number as "episode"."""
        with self._lock:
            line = episode_line(self.episode_id(summary["episode"]), {"session": self.session_id, **summary})
            self._append(EPISODES_FILE, line)

    def _append(self, file_name: str, line: Mapping[str, Any]) -> None:
        """One write() of the whole line on an O_APPEND descriptor, then fsync. A file left
        by a killed session may end in a torn line: it is closed with a newline first, so
        the torn piece stays one unreadable line (skipped by the report) instead of gluing
        itself to this session's first line."""
        data = dumps_line(line).encode("utf-8")
        try:
            descriptor = os.open(self._inside(file_name), os.O_RDWR | os.O_APPEND | os.O_CREAT, 0o644)
        except OSError as error:
            raise _write_failure(file_name, error) from None
        try:
            if file_name not in self._checked_tails and _ends_torn(descriptor):
                data = b"\n" + data
            self._checked_tails.add(file_name)
            _append_whole(descriptor, data)
        except OSError as error:
            self._checked_tails.discard(file_name)  # should the cut have failed, look again next time
            raise _write_failure(file_name, error) from None
        finally:
            os.close(descriptor)


def _append_whole(descriptor: int, data: bytes) -> None:
    """Append all of `data` and fsync, or leave the file as it was and raise the OSError."""
    good_size = os.fstat(descriptor).st_size
    try:
        view = memoryview(data)
        while view:  # write() may write less than asked (signals, full disks)
            view = view[os.write(descriptor, view):]
        os.fsync(descriptor)
    except OSError:
        os.ftruncate(descriptor, good_size)  # the piece that fit goes: no torn line remains
        raise


def _ends_torn(descriptor: int) -> bool:
    """Whether the file is non-empty and its last byte is not a newline."""
    size = os.fstat(descriptor).st_size
    return size > 0 and os.pread(descriptor, 1, size - 1) != b"\n"


def read_jsonl(path: Path) -> tuple[list[dict[str, Any]], int]:
    """All complete lines of a JSONL file that are JSON objects, and how many lines were
    unreadable (a torn last line after a kill is expected and skipped). Bounded and safe on
    damaged files: see vlmnav_app/jsonl.py."""
    content = read_jsonl_objects(path)
    return content.rows, content.bad_lines


# -- the shape of a decision line: what a report (the console's, a study's) reads, with its type


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number_or_none(value: Any) -> bool:
    return value is None or _is_number(value)


def _choice(value: Any) -> bool:
    return value is None or (isinstance(value, int) and not isinstance(value, bool))


def _mapping_or_none(value: Any) -> bool:
    return value is None or isinstance(value, dict)


def _candidate(value: Any) -> bool:
    return isinstance(value, dict) and _choice(value.get("number")) and _is_number(value.get("theta"))


def _pose(value: Any) -> bool:
    return value is None or (isinstance(value, list) and len(value) == 3 and all(map(_number_or_none, value)))


def decision_is_well_formed(row: Mapping[str, Any]) -> bool:
    """Whether every field the report reads has its type (a damaged or hand-edited line may
    hold a string where a number belongs): the line is skipped and counted otherwise."""
    candidates = row.get("candidates", [])
    return (
        _choice(row.get("vlm_choice")) and _choice(row.get("human_choice"))
        and all(_number_or_none(row.get(key)) for key in ("angle_difference_deg", "vlm_theta", "human_theta"))
        and all(_mapping_or_none(row.get(key)) for key in ("goal", "outcome", "usage", "images"))
        and _pose(row.get("pose"))
        and isinstance(candidates, list) and all(map(_candidate, candidates))
        and isinstance(row.get("agreed", False), (bool, type(None)))
    )
