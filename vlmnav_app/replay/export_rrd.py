"""`vlmnav-app export RUN --format rrd --out DIR`: a Rerun recording per episode (`rerun FILE.rrd`
opens it in Rerun's viewer). rerun-sdk is an optional extra (`pip install -e '.[rerun]'`).

On the timeline "step" (one tick per step): the camera image, the annotated image and the
explored map (the stored JPEGs as they are: nothing is re-encoded), the agent's pose and path so
far and the step's candidates in 3D (world metres, z up), the prompt and the raw answer as text,
the executed action and the measures as scalars. Static: what produced the episode and how it
ended, and the scene's meshes (binary glTF) where the scene still loads (with a note when its
content changed since the run). Texts from the run are logged as plain text, never as Markdown.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

from ..errors import UserError
from ..scenes.meshes import scene_mesh_glb
from . import export_fields as fields
from .export_limits import progress
from .reader import ReplayEpisode, ReplayRun, ReplayStep
from .scene_check import check_scene
from .texts import step_texts

try:
    import rerun as rr
except ImportError:  # an optional extra: the other formats work without it
    rr = None  # type: ignore[assignment]  # the module or None: export() checks before use

APPLICATION_ID = "vlmnav"
TIMELINE = "step"
AGENT_Z = 0.1  # metres: the path and arrows just above the floor
HEADING_M = 0.4


def export_rrds(episodes: list[tuple[ReplayRun, ReplayEpisode]], out: Path, show_progress: bool = False) -> list[Path]:
    """One .rrd per episode in the folder `out` (made if missing), or the one file `out` (.rrd)."""
    if rr is None:
        raise UserError("--format rrd needs rerun-sdk: pip install -e '.[rerun]'")
    if out.suffix.lower() == ".rrd":
        if len(episodes) != 1:
            raise UserError(f"--out {out}: one .rrd holds one episode and the run has {len(episodes)}: "
                            "name a folder, or one episode with --episode ID")
        targets = [out]
    else:
        targets = [out / f"{index:03d}_{_file_part(episode.id)}.rrd" for index, (_, episode) in enumerate(episodes)]
    if not out.parent.is_dir():
        raise UserError(f"--out {out}: the folder {out.parent} does not exist")
    targets[0].parent.mkdir(exist_ok=True)
    for (run, episode), target in zip(episodes, targets):
        export_rrd(run, episode, target, show_progress)
    return targets


def _file_part(text: str) -> str:
    """An episode id as a file name: letters, digits, - and _ only (ids hold '#', spaces)."""
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_")[:60] or "episode"


def export_rrd(run: ReplayRun, episode: ReplayEpisode, out: Path, show_progress: bool = False) -> int:
    """Write one episode's recording; returns its steps."""
    recording = rr.RecordingStream(APPLICATION_ID, recording_id=f"{run.path.name}/{episode.id}")
    recording.save(out)
    _static(recording, run, episode)
    path: list[list[float]] = []
    for position, step in progress(enumerate(episode.steps), len(episode.steps), f"rrd {episode.id}",
                                   show_progress, unit="step"):
        recording.set_time(TIMELINE, sequence=position)
        _images(recording, step)
        _world(recording, step, path)
        _texts(recording, step, episode.chooser)
        _scalars(recording, step)
    recording.flush()
    recording.disconnect()
    return len(episode.steps)


def _static(recording, run: ReplayRun, episode: ReplayEpisode) -> None:
    about = (f"{run.kind} run {run.path.name}, episode {episode.id}\nscene: {episode.scene}\n"
             f"method: {episode.method}\nbackend: {episode.backend}\ngoal(s): {', '.join(episode.goals)}\n"
             f"{len(episode.steps)} steps; result: {episode.outcome_text()}")
    check = check_scene(episode, run)  # the stored scene, as the replay's 3D view loads it
    if check.note:
        about += f"\nscene note: {check.note}"
    recording.log("episode", rr.TextDocument(about, media_type="text/plain"), static=True)
    recording.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    if check.scene is not None:
        recording.log("world/scene", rr.Asset3D(contents=scene_mesh_glb(check.scene), media_type="model/gltf-binary"),
                      static=True)


def _images(recording, step: ReplayStep) -> None:
    for kind, entity in (("raw", "camera"), ("annotated", "annotated"), ("map", "map")):
        image = step.images.get(kind)
        if image is not None:
            recording.log(entity, rr.EncodedImage(contents=image.read_bytes(), media_type="image/jpeg"))


def _world(recording, step: ReplayStep, path: list[list[float]]) -> None:
    x, y, yaw = fields.pose(step)
    if math.isnan(x):
        return
    path.append([x, y, AGENT_Z])
    recording.log("world/path", rr.LineStrips3D([path], colors=[(60, 120, 255)]))
    recording.log("world/agent", rr.Arrows3D(origins=[[x, y, AGENT_Z]],
                                             vectors=[[HEADING_M * math.cos(yaw), HEADING_M * math.sin(yaw), 0.0]],
                                             colors=[(255, 60, 60)]))
    offered = [c for c in (step.event.get("proposal") or {}).get("candidates", []) if isinstance(c, dict)]
    executed = fields.candidate(step)
    vectors = [[float(c["r"]) * math.cos(yaw + float(c["theta"])), float(c["r"]) * math.sin(yaw + float(c["theta"])), 0.0]
               for c in offered]
    recording.log("world/candidates", rr.Arrows3D(
        origins=[[x, y, AGENT_Z]] * len(offered), vectors=vectors, labels=[str(c["number"]) for c in offered],
        colors=[(40, 200, 80) if c["number"] == executed else (230, 40, 40) for c in offered]))


def _texts(recording, step: ReplayStep, backend: str) -> None:
    texts = step_texts(step, backend)
    recording.log("text/prompt", rr.TextDocument(texts.prompt, media_type="text/plain"))
    recording.log("text/answer", rr.TextDocument(texts.answer, media_type="text/plain"))
    recording.log("text/chosen", rr.TextLog(f"{texts.chosen} · {texts.outcome}"))


def _scalars(recording, step: ReplayStep) -> None:
    theta, r, stop = fields.action(step)
    usage = step.event.get("usage") or {}
    values = {
        "action/theta": theta, "action/r": r, "action/stop": stop, "action/candidate": fields.candidate(step),
        "choice/model": fields.model_choice(step), "choice/human": fields.human_choice(step),
        "measures/distance_to_goal": fields.distance_to_goal(step), "measures/collided": float(fields.collided(step)),
        "measures/path_length": _number((step.event.get("outcome") or {}).get("path_length_m")),
        "usage/input_tokens": _number(usage.get("input_tokens")), "usage/cost_usd": _number(usage.get("cost_usd")),
    }
    for entity, value in values.items():
        if math.isfinite(value):  # NaN: not recorded; inf: the goal unreachable
            recording.log(f"scalars/{entity}", rr.Scalars(float(value)))


def _number(value) -> float:
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan
