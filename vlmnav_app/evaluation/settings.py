"""Evaluation settings: every number an evaluation depends on, with its default in one place.

The settings that change results form the run's fingerprint (stored in DIR/config.json): a
resumed run must have the same fingerprint. Which episodes are selected (`episodes`, `scenes`),
how many worker processes run them and how long a remote VLM is waited for (`vlm_timeout_s`,
`vlm_retries`) are not part of it: a resumed run may extend the selection.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from ..core.settings import EpisodeSettings
from ..defaults import MAX_STEPS as DEFAULT_MAX_STEPS
from ..defaults import SUCCESS_DISTANCE_M as DEFAULT_SUCCESS_DISTANCE_M
from ..errors import UserError

# Where `eval` runs episodes: this machine's processes, or shards on a Ray cluster (an extra).
EXECUTORS = ("local", "ray")
from ..plugins import METHODS, NAVIGABILITY_MODES, backend_display

# The episode fields EvalSettings shares with EpisodeSettings (same names, same checks).
_EPISODE_FIELDS = ("method", "vlm", "success_distance_m", "allow_slide", "hfov_deg", "width", "height",
                   "history", "navigability", "depth_noise", "method_overrides", "vlm_timeout_s", "vlm_retries",
                   "vlm_max_concurrent", "vlm_requests_per_minute")


@dataclass(frozen=True)
class EvalSettings:
    task: str = "objectnav"  # "objectnav" | "goat"
    method: str = METHODS.default  # "vlmnav"
    vlm: str = "oracle"  # backend name for vlm.registry.make_backend
    model: str = ""  # model id for remote backends ("" = the backend's default)
    base_url: str = ""  # remote backends: another server (a local OpenAI-compatible one, say)
    episode_file: str = ""  # "" = the bundled set for the task
    success_distance_m: float = DEFAULT_SUCCESS_DISTANCE_M
    max_steps: int | None = None  # per subtask; None = DEFAULT_MAX_STEPS[task]
    allow_slide: bool = True
    hfov_deg: float | None = None  # None = the camera default (131)
    width: int | None = None  # image size; None = the simulator's default
    height: int | None = None
    history: int | None = None  # None = the method default (0)
    navigability: str | None = None  # None = the method default (footprint, MethodSettings)
    depth_noise: float | None = None  # None = noiseless depth
    seed: int = 0
    # The random policy's chance of answering "yes, stop" (its backend default 0 never stops, so
    # it could never succeed: as a floor it should be able to succeed by luck).
    random_stop_probability: float = 0.1
    # Extra MethodSettings fields by name, for sweeps over settings without a flag.
    method_overrides: dict[str, Any] = field(default_factory=dict)
    # Which episodes (not part of the fingerprint).
    episodes: int | None = None
    scenes: tuple[str, ...] = ()
    # How patiently a remote VLM is waited for (not part of the fingerprint, like the number of
    # workers: a call that still fails is recorded with its error kind in steps.jsonl).
    # None = the backend's defaults (60 s per attempt, 4 retries with backoff).
    vlm_timeout_s: float | None = None
    vlm_retries: int | None = None
    # The shared limiter's limits (vlm/limiter.py; not part of the fingerprint either).
    vlm_max_concurrent: int | None = None
    vlm_requests_per_minute: float | None = None
    # The replay images (annotated view, camera image, explored map per step, JPEG; ~60 KB a
    # step, docs/EVALUATION.md): off for large sweeps. Not part of the fingerprint.
    replay_images: bool = True

    def __post_init__(self) -> None:
        if self.task not in DEFAULT_MAX_STEPS:
            raise UserError(f"--task: expected objectnav or goat, got {self.task!r}")
        self.episode_settings()  # the shared checks (method, backend, numbers), one definition
        if self.episodes is not None and self.episodes < 1:
            raise UserError(f"--episodes: must be at least 1, got {self.episodes}")
        # hfov and resolution are checked by the simulator's CameraConfig when the run starts.

    @property
    def steps_per_subtask(self) -> int:
        return self.max_steps if self.max_steps is not None else DEFAULT_MAX_STEPS[self.task]

    def episode_settings(self) -> EpisodeSettings:
        """What one episode of this evaluation runs with (the core's settings)."""
        return EpisodeSettings(
            **{name: getattr(self, name) for name in _EPISODE_FIELDS},
            model=self.model or None,
            base_url=self.base_url or None,
            max_steps=self.steps_per_subtask,
            random_stop_probability=self.random_stop_probability,
        )

    def with_(self, **changes: Any) -> "EvalSettings":
        return replace(self, **changes)

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["scenes"] = list(self.scenes)
        return data

    @staticmethod
    def from_json(data: dict[str, Any]) -> "EvalSettings":
        known = {f.name for f in fields(EvalSettings)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise UserError(f"unknown evaluation setting {unknown[0]!r}")
        data = dict(data)
        if "scenes" in data:
            data["scenes"] = tuple(data["scenes"])
        return EvalSettings(**data)

    def result_settings(self) -> dict[str, Any]:
        """The settings that change results (the fingerprint's input)."""
        data = self.to_json()
        # The file is fingerprinted by content; timeouts and retries only decide how long to wait.
        for name in ("episodes", "scenes", "episode_file", "vlm_timeout_s", "vlm_retries", "vlm_max_concurrent",
                     "vlm_requests_per_minute", "replay_images"):
            data.pop(name)
        data["max_steps"] = self.steps_per_subtask
        if self.vlm != "random":
            data.pop("random_stop_probability")
        return data

    def backend(self) -> str:
        """Who chooses the actions, as tables, summaries and plots name it."""
        return backend_display(self.vlm, self.model)

    def label(self) -> str:
        """A short row label for tables: the method plus whatever differs from the defaults."""
        parts = [self.method]
        if self.vlm != "oracle":
            parts.append(self.vlm if not self.model else f"{self.vlm}:{self.model}")
        if self.navigability or self.method == "vlmnav":
            parts.append(self.navigability or NAVIGABILITY_MODES.default)  # only vlmnav uses it by default
        if not self.allow_slide:
            parts.append("no slide")
        if self.hfov_deg is not None:
            parts.append(f"fov {self.hfov_deg:g}")
        if self.history:
            parts.append(f"history {self.history}")
        if self.depth_noise:
            parts.append(f"depth noise {self.depth_noise:g}")
        if self.vlm == "random" and self.random_stop_probability != 0.1:
            parts.append(f"stop p {self.random_stop_probability:g}")
        for section, values in sorted(self.method_overrides.items()):
            items = values.items() if isinstance(values, dict) else [("", values)]
            parts += [f"{section}.{key}={value}" if key else f"{section}={value}" for key, value in sorted(items)]
        return parts[0] + (f" ({', '.join(parts[1:])})" if len(parts) > 1 else "")


def file_digest(path: Path, extra_files: list[Path] = ()) -> str:
    """sha256 over a file and the files it references (an episode set's JPEGs)."""
    digest = hashlib.sha256(path.read_bytes())
    for extra in sorted(extra_files):
        digest.update(str(extra.name).encode())
        digest.update(extra.read_bytes())
    return digest.hexdigest()


def fingerprint(settings: EvalSettings, episode_set_digest: str) -> str:
    payload = {"settings": settings.result_settings(), "episode_set": episode_set_digest}
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
