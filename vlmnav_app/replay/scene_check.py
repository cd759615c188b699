"""The stored run's scene, loaded for the 3D view, and whether it is still the one the run saw
(its content digest was stored with every step)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

from vlmnav_app.core.build import resolve_scene
from vlmnav_app.errors import UserError
from vlmnav_app.sim.scene_maps import scene_content_digest

from .reader import ReplayEpisode, ReplayRun, ReplayStep


@dataclass
class SceneCheck:
    scene: Any  # the Scene, or None when it cannot be loaded
    note: str = ""  # what the viewer says: changed since, or not found


def seen_pose(step: ReplayStep) -> tuple[float, float, float]:
    """Where the step's view was taken (x, y, yaw), for the 3D view; the origin if not stored."""
    # A cast, not a conversion: the step line stores pose_seen as [x, y, yaw] and the view
    # draws what was stored.
    return cast("tuple[float, float, float]", tuple(step.event.get("pose_seen") or (0.0, 0.0, 0.0)))


def check_scene(episode: ReplayEpisode, run: ReplayRun) -> SceneCheck:
    if not episode.scene:
        return SceneCheck(None, "the run names no scene: no 3D view")
    episode_file = str(run.settings.get("episode_file") or "")
    base = Path(episode_file).parent if episode_file else None
    try:
        scene = resolve_scene(episode.scene, base)
    except (UserError, OSError, ValueError) as error:
        return SceneCheck(None, f"scene {episode.scene!r} cannot be loaded now ({error}): no 3D view")
    digest = scene_content_digest(scene)
    if episode.scene_digest and digest != episode.scene_digest:
        return SceneCheck(scene, f"scene {episode.scene!r} changed since this run was recorded (its content "
                                 f"digest was {episode.scene_digest}, now {digest}): the 3D view shows "
                                 "today's scene, the images are the stored ones")
    return SceneCheck(scene)
