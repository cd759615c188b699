"""Evaluation settings: every number an evaluation depends on, with its default in one place.

The settings that change results form the run's fingerprint (stored in DIR/config.json): a
resumed run must have the same fingerprint. Which episodes are selected (`episodes`, `scenes`),
how many worker processes run them and how long a remote VLM is waited for (`vlm_timeout_s`,
`vlm_retries`) are not part of it: a resumed run may extend the selection.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any, Sequence

from ..core.settings import EpisodeSettings
from ..defaults import MAX_STEPS as DEFAULT_MAX_STEPS
from ..defaults import REPLAY_IMAGES
from ..errors import UserError

# Where `eval` runs episodes: this machine's processes, or shards on a Ray cluster (an extra).
EXECUTORS = ("local", "ray")
from ..plugins import BACKENDS, METHODS, NAVIGABILITY_MODES, backend_display

# What only an evaluation adds to its episodes' settings (the rest is an EpisodeSettings).
EVAL_FIELDS = ("task", "episode_file", "seed", "episodes", "scenes", "replay_images")
# The episode settings an evaluation starts from: the oracle chooses (no key needed), and the
# random policy may stop by luck (its own default, 0, never stops, so as a floor it could never
# succeed).
EVAL_EPISODE_DEFAULTS = EpisodeSettings(vlm="oracle", random_stop_probability=0.1)


@dataclass(frozen=True)
class EvalSettings:
    """An evaluation: its task and selection around the `EpisodeSettings` every episode runs
    with (composed, not copied). Build one with `EvalSettings.of(method=..., vlm=..., task=...)`,
    whose flat names are those of the eval flags, sweep files and config.json; the episode's step
    budget is the task's unless `max_steps` is given."""

    task: str = "objectnav"  # "objectnav" | "goat"
    episode: EpisodeSettings = EVAL_EPISODE_DEFAULTS
    episode_file: str = ""  # "" = the bundled set for the task
    seed: int = 0
    # Which episodes (not part of the fingerprint).
    episodes: int | None = None
    scenes: tuple[str, ...] = ()
    # The replay images (defaults.REPLAY_IMAGES): off for large sweeps. Not part of the fingerprint.
    replay_images: bool = REPLAY_IMAGES

    def __post_init__(self) -> None:
        if self.task not in DEFAULT_MAX_STEPS:
            raise UserError(f"--task: expected objectnav or goat, got {self.task!r}")
        if self.episode.vlm is None:
            raise UserError("an evaluation names its backend (--vlm)")
        if self.episodes is not None and self.episodes < 1:
            raise UserError(f"--episodes: must be at least 1, got {self.episodes}")
        # hfov and resolution are checked by the simulator's CameraConfig when the run starts.

    @staticmethod
    def of(**flat: Any) -> "EvalSettings":
        """From flat names (the eval flags' fields, a sweep's keys, config.json's "settings"):
        the episode's go to its EpisodeSettings, checked there; an unknown name is refused."""
        unknown = sorted(set(flat) - set(EVAL_FIELDS) - EPISODE_FIELDS)
        if unknown:
            raise UserError(f"unknown evaluation setting {unknown[0]!r}")
        task = flat.get("task", EvalSettings.task)
        episode = {k: v for k, v in flat.items() if k in EPISODE_FIELDS}
        if episode.get("max_steps") is None:
            episode["max_steps"] = DEFAULT_MAX_STEPS.get(task, EVAL_EPISODE_DEFAULTS.max_steps)
        for name in ("model", "base_url"):  # "" in flags and files means the backend's own
            if name in episode:
                episode[name] = episode[name] or None
        if "scenes" in flat:
            flat = {**flat, "scenes": tuple(flat["scenes"])}
        return EvalSettings(episode=replace(EVAL_EPISODE_DEFAULTS, **episode),
                            **{k: v for k, v in flat.items() if k in EVAL_FIELDS})

    @property
    def steps_per_subtask(self) -> int:
        return self.episode.max_steps

    @property
    def method(self) -> str:
        return self.episode.method

    @property
    def vlm(self) -> str:
        return str(self.episode.vlm)

    def with_(self, **changes: Any) -> "EvalSettings":
        """The same settings with some flat names changed (None: back to the default)."""
        flat = self.to_json()
        for name, value in changes.items():
            flat[name] = value if value is not None else _flat_default(name)
        return EvalSettings.of(**flat)

    def to_json(self) -> dict[str, Any]:
        """Flat, as config.json and the fingerprint have always had it (runs on disk resume)."""
        data = {name: getattr(self, name) for name in EVAL_FIELDS}
        data["scenes"] = list(self.scenes)
        episode = asdict(self.episode)
        episode["model"], episode["base_url"] = episode["model"] or "", episode["base_url"] or ""
        return {**episode, **data}

    @staticmethod
    def from_json(data: dict[str, Any]) -> "EvalSettings":
        return EvalSettings.of(**data)

    def result_settings(self) -> dict[str, Any]:
        """The settings that change results (the fingerprint's input)."""
        data = self.to_json()
        # The file is fingerprinted by content; timeouts and retries only decide how long to wait.
        for name in ("episodes", "scenes", "episode_file", "vlm_timeout_s", "vlm_retries", "vlm_max_concurrent",
                     "vlm_requests_per_minute", "replay_images"):
            data.pop(name)
        data["max_steps"] = self.steps_per_subtask
        if not BACKENDS.spec(self.vlm).takes_stop_probability:
            data.pop("random_stop_probability")
        return data

    def backend(self) -> str:
        """Who chooses the actions, as tables, summaries and plots name it."""
        return backend_display(self.vlm, self.episode.model or "")

    def label(self) -> str:
        """A short row label for tables: the method plus whatever differs from the defaults."""
        parts = [self.method]
        if self.vlm != EVAL_EPISODE_DEFAULTS.vlm:  # the default chooser needs no word
            parts.append(self.vlm if not self.episode.model else f"{self.vlm}:{self.episode.model}")
        if self.episode.navigability or METHODS.spec(self.method).uses_navigability:
            parts.append(self.episode.navigability or NAVIGABILITY_MODES.default)
        if not self.episode.allow_slide:
            parts.append("no slide")
        if self.episode.hfov_deg is not None:
            parts.append(f"fov {self.episode.hfov_deg:g}")
        if self.episode.history:
            parts.append(f"history {self.episode.history}")
        if self.episode.depth_noise:
            parts.append(f"depth noise {self.episode.depth_noise:g}")
        if BACKENDS.spec(self.vlm).takes_stop_probability \
                and self.episode.random_stop_probability != EVAL_EPISODE_DEFAULTS.random_stop_probability:
            parts.append(f"stop p {self.episode.random_stop_probability:g}")
        for section, values in sorted(self.episode.method_overrides.items()):
            items = values.items() if isinstance(values, dict) else [("", values)]
            parts += [f"{section}.{key}={value}" if key else f"{section}={value}" for key, value in sorted(items)]
        return parts[0] + (f" ({', '.join(parts[1:])})" if len(parts) > 1 else "")


EPISODE_FIELDS = frozenset(f.name for f in fields(EpisodeSettings))
FLAT_FIELDS = tuple(EVAL_FIELDS) + tuple(f.name for f in fields(EpisodeSettings))  # sweep keys, config.json


def _flat_default(name: str) -> Any:
    if name in EPISODE_FIELDS:
        return getattr(EVAL_EPISODE_DEFAULTS, name) if name != "max_steps" else None
    return getattr(EvalSettings, name)


def file_digest(path: Path, extra_files: Sequence[Path] = ()) -> str:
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
