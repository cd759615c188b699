"""The one writer of replay images and step lines, shared by `episode`, `eval` and the console's
recorder (the line format is core/run_format.py's).

A replay needs, per step, the core's `StepEvent` (poses, candidates, decision, usage, the
method's StepRecord with the exact prompts and raw answers) plus the images a person saw: the
annotated view (the executed arrow highlighted), the raw camera image and the explored map.
Nothing is recomputed from the model when it plays back, so a Gemini run replays without a key.
Everything comes from the step's `StepResult`: this module never reads the live stepper.

Images are JPEG, written to a temporary name then renamed (and fsync'ed) before the line that
names them (eval's: before its episode's line, `ReplayImageWriter.defer_sync`), under names
built here from counters only (never from outside text), always inside the run directory.
"""

from __future__ import annotations

import contextlib
import os
import re
import threading
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import UserError
from ..sim.scene_maps import scene_content_digest
from ..vlm.images import jpeg_bytes  # the model's images' encoder: the same bytes for the same image
from .run_format import IMAGES_DIR, step_line

IMAGE_KINDS = ("annotated", "raw", "map")
DEFAULT_JPEG_QUALITY = 90
_PREFIX = re.compile(r"^[A-Za-z0-9_]{1,80}$")
_IMAGE_NAME = re.compile(rf"^{IMAGES_DIR}/[A-Za-z0-9_]{{1,80}}_[A-Za-z0-9]+\.jpg$")


class ReplayImageWriter:
    """Writes one step's images as JPEG under `directory/images/`; returns their relative names."""

    def __init__(self, directory: Path | str, jpeg_quality: int = DEFAULT_JPEG_QUALITY):
        self.directory = Path(directory).resolve()
        self.jpeg_quality = jpeg_quality
        self._unsynced: list[Path] | None = None  # deferred fsyncs (`defer_sync`), else None
        self._unsynced_lock = threading.Lock()
        self._sync_lock = threading.Lock()
        try:
            (self.directory / IMAGES_DIR).mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise UserError(f"cannot create {self.directory / IMAGES_DIR}: {error.strerror}") from None

    def name(self, prefix: str, kind: str) -> str:
        if not _PREFIX.match(prefix) or not kind.isalnum():
            raise ValueError(f"bad image name {prefix!r}/{kind!r}")
        return f"{IMAGES_DIR}/{prefix}_{kind}.jpg"

    def inside(self, relative: str) -> Path:
        """The absolute path of a generated relative name, refusing anything that escapes."""
        path = (self.directory / relative).resolve()
        if self.directory not in path.parents:
            raise ValueError(f"refusing to write outside {self.directory}: {relative!r}")
        return path

    def write_one(self, name: str, image: np.ndarray) -> str:
        """Write `image` under the generated relative `name` (whole, or not at all)."""
        return self.write_bytes(name, jpeg_bytes(image, self.jpeg_quality))

    def write_bytes(self, name: str, data: bytes) -> str:
        """Write JPEG bytes under `name`, which must be one of the names `name()` makes (a Ray
        actor's images arrive here by name: nothing else may be written)."""
        if not _IMAGE_NAME.match(name):
            raise ValueError(f"not a replay image name: {name!r}")
        path = self.inside(name)
        temporary = path.with_name(path.name + ".part")
        try:
            with open(temporary, "wb") as handle:
                handle.write(data)
                handle.flush()
                if self._unsynced is None:
                    os.fsync(handle.fileno())
            os.replace(temporary, path)
        except OSError:
            with contextlib.suppress(OSError):
                temporary.unlink()  # a half-written image would only take space
            raise
        if self._unsynced is not None:
            with self._unsynced_lock:
                self._unsynced.append(path)
        return name

    def defer_sync(self) -> None:
        """From now on an image is fsynced by `sync()`, not before its line: for eval, whose
        source of truth is the episode's line (written after `sync()`); a step line without its
        episode's is dropped on resume. fsyncs in a row after an episode took about half the CPU
        of one after each image (docs/BENCHMARKS.md, issue 30)."""
        with self._unsynced_lock:
            if self._unsynced is None:
                self._unsynced = []

    def sync(self) -> None:
        """fsync every image written since the last `sync` (with `defer_sync`; else none waits)."""
        # One sync at a time: a sync that finds the list empty while another thread is still
        # fsyncing its images (its own among them) must not return before those are done.
        with self._sync_lock:
            with self._unsynced_lock:
                paths, self._unsynced = (self._unsynced, []) if self._unsynced is not None else ([], None)
            for path in paths:
                try:
                    descriptor = os.open(path, os.O_RDONLY)
                except FileNotFoundError:
                    continue  # given back by `remove` (its line was not written): nothing to keep
                try:
                    os.fsync(descriptor)
                finally:
                    os.close(descriptor)

    def write(self, prefix: str, images: Mapping[str, np.ndarray | None]) -> dict[str, str]:
        """Every image that is not None, as `images/<prefix>_<kind>.jpg`."""
        written = {}
        try:
            for kind, image in images.items():
                if image is not None:
                    written[kind] = self.write_one(self.name(prefix, kind), image)
        except OSError:
            self.remove(written)
            raise
        return written

    def remove(self, names: Mapping[str, str]) -> None:
        """Give back the space of images no line will name (the line's write failed)."""
        for name in names.values():
            with contextlib.suppress(OSError, ValueError):
                self.inside(name).unlink()


def step_images(result: Any) -> dict[str, np.ndarray | None]:
    """What a replay shows of a step (`result`: the stepper's StepResult): the view as the model
    saw it with the executed number highlighted (none for a STOP), the raw camera image where it
    was seen, and the explored map with that step's candidates. A teleop move has no proposal:
    its raw image is the view it arrived at."""
    proposal, decision, event = result.proposal, result.decision, result.event
    if event.executed.chooser == "teleop" or proposal is None:
        return {"raw": result.observation.rgb}
    chosen = result.chosen_number()
    if event.executed.stop:
        # A STOP moves along no arrow: the action question's number (asked before the stop
        # question) is not drawn, as the console does not draw it.
        annotated = getattr(proposal, "annotated", None)
    elif decision is not None and decision.redraw is None and decision.candidates is None \
            and chosen == decision.action and decision.annotated_chosen is not None:
        annotated = decision.annotated_chosen  # the same drawing, made when the VLM chose
        # (not PIVOT's, whose final samples differ from the proposal's arrows)
    elif hasattr(proposal, "annotated_with"):
        annotated = proposal.annotated_with(chosen)
    else:
        annotated = getattr(proposal, "annotated", None)
    return {
        "annotated": annotated,
        "raw": proposal.obs.rgb,
        "map": result.map_image() if result.map_image is not None else None,
    }


def scene_digest(env: Any) -> tuple[str, str]:
    """The scene's name and content digest, from the env (what a replay compares)."""
    scene = getattr(env, "scene", None)
    if scene is None:
        return "", ""
    return str(scene.name), scene_content_digest(scene)


class StepReplayLog:
    """The three front ends' common use: one image writer, and the step's line in the run format.
    Without images (`images=False`, `--no-images`, or no run directory: `directory` None) the
    lines are the same, naming no image."""

    def __init__(self, directory: Path | str | None, *, images: bool = True,
                 jpeg_quality: int = DEFAULT_JPEG_QUALITY):
        if images and directory is None:
            raise ValueError("replay images need a run directory")
        self.images = ReplayImageWriter(directory, jpeg_quality) if images and directory is not None else None
        self._scenes: dict[int, tuple[Any, tuple[str, str]]] = {}  # id -> (scene kept alive, digest)

    def step_line(self, env: Any, result: Any, episode_id: str, prefix: str,
                  extras: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Write the step's images (unless switched off) and return its steps.jsonl line
        (`env`: where the scene's name and digest come from)."""
        written = self.images.write(prefix, step_images(result)) if self.images is not None else {}
        return step_line(episode_id, result.event, result.measures, written, self._scene(env), extras)

    def _scene(self, env: Any) -> tuple[str, str]:
        scene = getattr(env, "scene", None)
        if id(scene) not in self._scenes:  # the digest hashes the whole scene: once per scene object
            self._scenes[id(scene)] = (scene, scene_digest(env))
        return self._scenes[id(scene)][1]
