"""One headless episode: environment + agent + backend -> an `EpisodeResult` and its records.

The steps are the core's (`vlmnav_app.core.stepper`): propose -> decide -> commit -> move ->
measures; this module writes each step in the one run format (core/run_format.py, episode id
"episode"), and the summary from the core's measures. A stop ends the episode without moving; it succeeds when the pose where stop
was called lies in the goal's success region - the step limit never credits success. A crash in
the agent or the simulator ends the episode with `end_reason == "error"` and the error in the
summary line: what was recorded until then stays on disk.
"""

from __future__ import annotations

import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

from ..core.build import backend_label
from ..core.events import pose_json
from ..core.replay_log import StepReplayLog
from ..core.run_format import episode_line, manifest
from ..core.stepper import EpisodeStepper, StepResult
from ..defaults import MAX_STEPS_OBJECTNAV, REPLAY_IMAGES
from ..types import Goal, Pose2D
from .records import EpisodeWriter

EPISODE_ID = "episode"  # the one episode of an `episode` run

StepCallback = Callable[[dict[str, Any]], None]


@dataclass
class EpisodeResult:
    success: bool
    end_reason: str  # "stop" | "max_steps" | "error"
    steps: int
    max_steps: int
    shortest_path_m: float  # l: geodesic from the start to the success region (inf: unreachable)
    path_length_m: float  # p: metres actually travelled, slides included
    spl: float  # S * l / max(p, l)
    final_distance_m: float  # geodesic from the final pose
    collisions: int = 0
    vlm_calls: int = 0
    vlm_errors: int = 0  # calls the backend reported failed (timeouts, HTTP errors, blocked)
    vlm_error_kinds: dict[str, int] = field(default_factory=dict)  # vlm_errors by kind (ERROR_KINDS)
    invalid_steps: int = 0  # steps whose action answer could not be used (fallback taken)
    input_tokens: int = 0
    output_tokens: int = 0
    cost_usd: float = 0.0
    image_bytes: int = 0  # JPEG bytes sent to the model (0 for offline policies)
    backend: str = ""  # label, e.g. "oracle (privileged, not a VLM)"
    model: str = ""  # the model versions the server reported, comma-separated
    wall_time_s: float = 0.0
    error: str | None = None
    out_dir: str | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def stopped(self) -> bool:
        return self.end_reason == "stop"

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["stopped"] = self.stopped
        return data


def run_episode(
    env: Any,
    agent: Any,
    backend: Any,
    goal: Goal,
    max_steps: int = MAX_STEPS_OBJECTNAV,
    out_dir: str | None = None,
    *,
    seed: int = 0,
    start: Pose2D | None = None,
    save_images: bool = REPLAY_IMAGES,
    metadata: dict[str, Any] | None = None,
    on_step: StepCallback | None = None,
) -> EpisodeResult:
    """Run one episode from `env.reset(seed, start, goal)`; write records to `out_dir` if given."""
    writer = EpisodeWriter(out_dir) if out_dir is not None else None
    replay = StepReplayLog(writer.dir if writer is not None else None, images=save_images and writer is not None)
    try:
        stepper = EpisodeStepper(env, agent, backend, max_steps=max_steps)
        started = time.monotonic()
        stepper.reset(goal, seed=seed, start=start)
        if not stepper.located:
            env.goal_field(goal)  # raises the simulator's one-line reason
        metadata = _metadata(dict(metadata or {}), goal, seed, stepper, env)
        if writer is not None:
            writer.write_manifest(_manifest(metadata, agent, backend))
        error = None
        try:
            while not stepper.done:
                _emit(env, stepper.step(), writer, replay, on_step)
        except Exception as exc:  # noqa: BLE001 - the episode ends, its records stay; the caller decides
            error = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}".strip()
            metadata["traceback"] = traceback.format_exc(limit=8)[-4000:]
        result = _result(stepper, backend, error, writer, metadata, time.monotonic() - started)
        if writer is not None:
            summary = result.to_json()
            summary["metadata"] = {k: v for k, v in metadata.items() if k != "settings"}  # run.json holds them
            writer.write_episode(episode_line(EPISODE_ID, summary))
        return result
    finally:
        if writer is not None:
            writer.close()


def _metadata(metadata: dict[str, Any], goal: Goal, seed: int, stepper: EpisodeStepper, env: Any) -> dict[str, Any]:
    metadata.setdefault("goal", _goal_json(goal))
    metadata.setdefault("seed", seed)
    metadata.setdefault("start", pose_json(stepper.start_pose))
    metadata.setdefault("allow_slide", getattr(env, "allow_slide", None))
    return metadata


def _manifest(metadata: dict[str, Any], agent: Any, backend: Any) -> dict[str, Any]:
    return manifest("episode", method=str(metadata.get("method") or getattr(agent, "name", "")),
                    backend=str(getattr(backend, "name", "")), backend_label=backend_label(backend),
                    settings=metadata.get("settings") or {},
                    **{k: metadata.get(k) for k in ("scene", "goal", "seed", "start", "allow_slide")})


def _emit(env: Any, result: StepResult, writer, replay: StepReplayLog, on_step) -> None:
    """The step's line in the run format (images first, then the line naming them)."""
    line = replay.step_line(env, result, EPISODE_ID, f"s{result.event.index:04d}")
    if writer is not None:
        writer.write_line(line)
    if on_step is not None:
        on_step(line)


def _result(stepper: EpisodeStepper, backend, error, writer, metadata, wall_time_s) -> EpisodeResult:
    values = stepper.values()
    return EpisodeResult(
        success=bool(values["success"]),
        end_reason="error" if error else (stepper.end_reason or "max_steps"),
        steps=values["steps"],
        max_steps=stepper.max_steps,
        shortest_path_m=values["shortest_path_m"],
        path_length_m=values["path_length_m"],
        spl=values["spl"],
        final_distance_m=_located(stepper.distance_to_goal()),
        collisions=values["collisions"],
        vlm_calls=values["vlm_calls"],
        vlm_errors=values["vlm_errors"],
        vlm_error_kinds=values["vlm_error_kinds"],
        invalid_steps=values["invalid_steps"],
        input_tokens=values["input_tokens"],
        output_tokens=values["output_tokens"],
        cost_usd=values["cost_usd"],
        image_bytes=values["image_bytes"],
        backend=backend_label(backend),
        model=", ".join(values["models"]),
        wall_time_s=wall_time_s,
        error=error,
        out_dir=str(writer.dir) if writer is not None else None,
        metadata=metadata,
    )


def _located(distance: float | None) -> float:
    """A distance of this episode's goal, which run_episode made sure is located."""
    assert distance is not None
    return distance


def _goal_json(goal: Goal) -> dict[str, Any]:
    return {"kind": goal.kind, "text": goal.text, "category": goal.category, "instance_id": goal.instance_id}
