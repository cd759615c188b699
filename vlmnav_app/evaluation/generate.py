"""Deterministic episode generation from scenes (`vlmnav-app episodes generate`).

The same settings and scene contents always give the same file, however a scene's path was
spelled: every random draw comes from a generator seeded by (seed, the scene's own name, its
content digest), episode ids and image names come from the scene's name, and a scene file is
referred to by its path relative to the episode file. Adding a scene does not change the others'
episodes. (The committed v1 sets were made by the earlier generator, seeded by the name as typed:
they are frozen data, not regenerated; see docs/EVALUATION.md.)

ObjectNav: per scene, `per_scene` episodes cycling over the six categories the scene holds (in a
seeded order). The start is a navigable pose (uniform yaw) whose geodesic distance to the
category's nearest success region is at least `min_geodesic_m`; the goal is reachable from it by
construction (the distance is finite).

GOAT: per scene, `per_scene` episodes of 5-10 subtasks, each modality at least once. Object goals
name a category present in the scene (any instance counts); description goals single out one
instance with the scene's own description of it; image goals show one instance, rendered by the
simulator from a navigable pose 0.5-2 m from its footprint, in front of it and facing it: of 24
such views, the one showing the object's whole width and covering most of the image (up to
30 %; at least 8 %, centred) is kept. Consecutive subtasks aim at different
objects whose regions lie at least `min_hop_m` apart (geodesic), so no subtask starts solved.
"""

from __future__ import annotations

import io
import math
import re
import zlib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..defaults import SUCCESS_DISTANCE_M
from ..errors import UserError
from ..scenes.catalog import is_scene_file
from ..types import Goal, GoalKind, Pose2D
from .episode_io import EpisodeFileError, save_episode_set
from .episode_set import Episode, EpisodeSet, GoalSpec, ViewPose
from ..core.build import build_env, resolve_scene
from ..core.settings import EpisodeSettings
from ..scenes import catalog
from ..scenes.categories import UnknownCategory, category
from ..scenes.geometry import object_footprint
from ..sim.camera import CameraConfig
from ..sim.scene_maps import scene_content_digest as scene_digest  # what the maps' cache keys on too

OBJECTNAV = ("sofa", "toilet", "tv", "plant", "chair", "bed")
MODALITIES: tuple[GoalKind, ...] = ("object", "description", "image")
FRONT_COS = math.cos(math.radians(75.0))  # image goals are seen from within 75 deg of the front


@dataclass(frozen=True)
class GenerateSettings:
    task: str
    per_scene: int | None = None  # None: 8 (ObjectNav) / 1 (GOAT)
    seed: int = 0
    min_geodesic_m: float = 2.0  # start -> (first) goal region
    scenes: tuple[str, ...] = ()  # names or paths; () = every bundled scene
    name: str = ""
    subtasks: tuple[int, int] = (5, 10)  # GOAT: inclusive range of subtasks per episode
    min_hop_m: float = 1.5  # GOAT: geodesic between consecutive subtasks' regions
    image_distance_m: tuple[float, float] = (0.5, 2.0)  # image goals: view distance to the footprint
    min_mask_fraction: float = 0.08  # image goals: share of the image the instance must cover
    enough_mask_fraction: float = 0.3  # image goals: more coverage than this is not preferred
    image_size: tuple[int, int] = (640, 360)  # image goals' camera: fixed, whatever the sim's default
    view_candidates: int = 24  # image goals: view poses rendered per instance (the best is kept)
    jpeg_quality: int = 85
    success_distance_m: float = SUCCESS_DISTANCE_M  # the regions generation measures distances to

    def __post_init__(self) -> None:
        if self.task not in ("objectnav", "goat"):
            raise UserError(f"--task: expected objectnav or goat, got {self.task!r}")
        if self.per_scene is not None and not 1 <= self.per_scene <= 1000:
            raise UserError(f"--per-scene: expected 1-1000, got {self.per_scene}")
        if not 0.0 <= self.min_geodesic_m <= 50.0:
            raise UserError(f"--min-geodesic: expected 0-50 m, got {self.min_geodesic_m}")

    @property
    def episodes_per_scene(self) -> int:
        return self.per_scene if self.per_scene is not None else (8 if self.task == "objectnav" else 1)


def _rng(seed: int, *keys: str) -> np.random.Generator:
    return np.random.default_rng([seed, *(zlib.crc32(k.encode()) for k in keys)])


def scene_names(requested: tuple[str, ...]) -> list[str]:
    if requested:
        return list(requested)

    return list(catalog.bundled_names())


@dataclass
class _SceneContext:
    """One scene's environment and the goal fields already computed for it.

    `name` is the scene's own name (ids, seeds, image names); `reference` is how the episode
    file refers to it: a bundled scene's name, or the scene file's resolved path (made relative
    to the episode file when saved), so no spelling of the path reaches the file."""

    name: str
    reference: str
    digest: str
    env: Any
    fields: dict[tuple, Any] = field(default_factory=dict)

    @property
    def scene(self):
        return self.env.scene

    def goal_field(self, goal: Goal):
        key = (goal.kind, goal.category, goal.instance_id)
        if key not in self.fields:
            self.fields[key] = self.env.goal_field(goal)
        return self.fields[key]


def image_stem(scene: str) -> str:
    """A file-name-safe stem for a scene's goal images, from the scene's name. A plain name stays
    as it is; any other ("../flats/a.json", a name with spaces) must not put '/' or '..' into the
    image's path (that wrote outside the output folder), so it becomes its safe part plus a
    digest of the whole (two names that clean up alike must not overwrite each other's images)."""
    if re.fullmatch(r"[A-Za-z0-9_-]+", scene):
        return scene
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", Path(scene).stem).strip("_") or "scene"
    return f"{stem}-{zlib.crc32(scene.encode()):08x}"


def scene_reference(requested: str) -> str:
    """A bundled scene's name as it is; a scene file's path resolved (".." and symlinks gone)."""
    if not is_scene_file(requested):
        return requested
    return Path(requested).resolve().as_posix()


def _open_scene(requested: str, settings: GenerateSettings) -> _SceneContext:
    scene = resolve_scene(requested, Path.cwd())
    env = build_env(scene, EpisodeSettings(success_distance_m=settings.success_distance_m))
    return _SceneContext(name=scene.name, reference=scene_reference(requested), digest=scene_digest(scene), env=env)


def _sample_start(ctx: _SceneContext, field_, rng: np.random.Generator, min_geodesic: float) -> tuple[Pose2D, float] | None:
    far_enough = np.isfinite(field_.field) & (field_.field >= min_geodesic)
    if not far_enough.any():
        return None
    grid = ctx.env.occupancy
    for _ in range(20):
        pose = grid.sample_pose(rng, far_enough)
        distance = float(field_.distance(pose.x, pose.y))
        if math.isfinite(distance) and distance >= min_geodesic:
            return pose, distance
    return None


# ----------------------------------------------------------------------------- ObjectNav


def _objectnav_episodes(ctx: _SceneContext, settings: GenerateSettings) -> list[Episode]:
    rng = _rng(settings.seed, "objectnav", ctx.name, ctx.digest)
    present = sorted({o.category for o in ctx.scene.objects} & set(OBJECTNAV))
    usable = [c for c in present if not ctx.goal_field(Goal.of_category(c)).empty]
    if not usable:
        return []
    order = [usable[i] for i in rng.permutation(len(usable))]
    episodes: list[Episode] = []
    attempts = 0
    while len(episodes) < settings.episodes_per_scene and attempts < 4 * settings.episodes_per_scene + 8:
        category = order[attempts % len(order)]
        attempts += 1
        field_ = ctx.goal_field(Goal.of_category(category))
        start = _sample_start(ctx, field_, rng, settings.min_geodesic_m)
        if start is None:
            continue
        pose, distance = start
        episodes.append(
            Episode(
                id=f"{ctx.name}-{len(episodes):03d}",
                scene=ctx.reference,
                start=pose,
                goals=(GoalSpec(kind="object", category=category),),
                start_geodesic_m=distance,
            )
        )
    return episodes


# ---------------------------------------------------------------------------------- GOAT


def _footprint_distance(obj, x: float, y: float) -> float:
    """Distance (m) from a point to an object's floor footprint (0 inside)."""
    polygon = np.asarray(object_footprint(obj), float)
    point = np.array([x, y])
    inside = True
    best = math.inf
    for i in range(len(polygon)):
        a, b = polygon[i], polygon[(i + 1) % len(polygon)]
        edge, rel = b - a, point - a
        t = float(np.clip(np.dot(rel, edge) / max(np.dot(edge, edge), 1e-12), 0.0, 1.0))
        best = min(best, float(np.linalg.norm(point - (a + t * edge))))
        if edge[0] * rel[1] - edge[1] * rel[0] < 0:  # counter-clockwise polygon: right of an edge
            inside = False
    return 0.0 if inside else best


def _render_view(ctx: _SceneContext, obj, settings: GenerateSettings, rng: np.random.Generator):
    """(jpeg bytes, view pose, mask fraction) of a good view of `obj`, or None.

    Candidates: navigable cells 0.5-2 m from the footprint, in front of the object (its local +y
    within 75 deg of the direction to the camera; any side if none is), facing its centre. Of up
    to `view_candidates` of them (in seeded order), a view qualifies when the instance covers at
    least `min_mask_fraction` of the image with its centre in the middle two thirds; the best
    qualifying view shows the object's whole width (not cut by the left or right border) and
    covers the most of the image, counting coverage only up to `enough_mask_fraction` (a
    wardrobe filling the frame says less than one seen whole). Ties: the first in seeded order.
    """
    grid = ctx.env.occupancy
    xs, ys = grid.cell_centers()
    low, high = settings.image_distance_m
    near = grid.free & (np.hypot(xs - obj.position[0], ys - obj.position[1]) <= high + max(obj.size[:2]))
    yaw = math.radians(obj.yaw_deg)
    front = np.array([-math.sin(yaw), math.cos(yaw)])  # the object's local +y in the world
    in_range, in_front = [], []
    for row, col in zip(*np.nonzero(near)):
        x, y = float(xs[row, col]), float(ys[row, col])
        if not low <= _footprint_distance(obj, x, y) <= high:
            continue
        in_range.append((x, y))
        offset = np.array([x - obj.position[0], y - obj.position[1]])
        if np.dot(offset, front) >= FRONT_COS * np.linalg.norm(offset):
            in_front.append((x, y))
    candidates = in_front or in_range
    if not candidates:
        return None

    world = ctx.env.world
    camera = CameraConfig(width=settings.image_size[0], height=settings.image_size[1])  # 131 deg, 1.5 m, 25 deg down
    body = world.body_of_owner[obj.id]
    best = None
    for i in rng.permutation(len(candidates))[: settings.view_candidates]:
        x, y = candidates[i]
        pose = Pose2D(x, y, math.atan2(obj.position[1] - y, obj.position[0] - x))
        obs = world.render(pose, camera)
        mask = obs.instance_mask == body
        fraction = float(mask.mean())
        if fraction < settings.min_mask_fraction or not _well_framed(mask):
            continue
        score = (not _cut_at_the_sides(mask), min(fraction, settings.enough_mask_fraction))
        if best is None or score > best[0]:
            best = (score, obs, pose, fraction)
    if best is None:
        return None
    _, obs, pose, fraction = best
    return _jpeg(obs.rgb, settings.jpeg_quality), pose, fraction


def _cut_at_the_sides(mask: np.ndarray) -> bool:
    """The instance touches the left or right image border (only part of its width is seen)."""
    return bool(mask[:, 0].any() or mask[:, -1].any())


def _well_framed(mask: np.ndarray) -> bool:
    """The instance's centre lies in the middle two thirds of the image, horizontally."""
    cols = np.nonzero(mask.any(axis=0))[0]
    if not len(cols):
        return False
    centre = (cols[0] + cols[-1]) / 2 / mask.shape[1]
    return 1 / 6 <= centre <= 5 / 6


def _jpeg(rgb: np.ndarray, quality: int) -> bytes:
    from PIL import Image

    buffer = io.BytesIO()
    Image.fromarray(rgb).save(buffer, format="JPEG", quality=quality, optimize=True)
    return buffer.getvalue()


def _plain_category(name: str) -> bool:
    """Object goals name categories whose id is the word itself ("bed", "tv"), because prompts
    show the category id; "coffee_table" or "lamp" (a "floor lamp") are left to the other kinds."""
    try:
        return category(name).noun.lower() == name
    except UnknownCategory:
        return False


def _goal_for(kind: GoalKind, obj) -> Goal:
    if kind == "object":
        return Goal.of_category(obj.category)
    return Goal(kind=kind, text=obj.description, category=obj.category, instance_id=obj.id)


def _hop(ctx: _SceneContext, previous: Goal | None, goal: Goal) -> float:
    """Geodesic from the previous goal's region to this goal's region (inf: no previous)."""
    if previous is None:
        return math.inf
    before = ctx.goal_field(previous)
    after = ctx.goal_field(goal)
    if before.empty:
        return math.inf
    return float(np.min(after.field[before.region]))


def _goat_episode(ctx: _SceneContext, settings: GenerateSettings, number: int, images: dict[str, bytes],
                  image_dir: str, views: dict[str, Any]) -> Episode | None:
    rng = _rng(settings.seed, "goat", ctx.name, ctx.digest, str(number))
    low, high = settings.subtasks
    count = int(rng.integers(low, high + 1))
    kinds = list(MODALITIES) + [MODALITIES[int(k)] for k in rng.integers(0, 3, count - 3)]
    kinds = [kinds[i] for i in rng.permutation(count)]
    objects = list(ctx.scene.objects)  # regions are computed lazily, for the candidates tried
    if len(objects) < 3:
        return None
    goals: list[GoalSpec] = []
    previous: Goal | None = None
    previous_object = None
    for index, kind in enumerate(kinds):
        chosen = None
        for hop_floor in (settings.min_hop_m, 0.5):
            for i in rng.permutation(len(objects)):
                obj = objects[i]
                if previous_object is not None and (obj.id == previous_object.id or obj.category == previous_object.category):
                    continue
                if kind == "description" and not obj.description.strip():
                    continue
                if kind == "object" and not _plain_category(obj.category):
                    continue
                goal = _goal_for(kind, obj)
                if ctx.goal_field(goal).empty or _hop(ctx, previous, goal) < hop_floor:
                    continue
                if kind == "image":
                    if obj.id not in views:
                        views[obj.id] = _render_view(ctx, obj, settings, _rng(settings.seed, "view", ctx.name, ctx.digest, obj.id))
                    if views[obj.id] is None:
                        continue
                chosen = (obj, goal)
                break
            if chosen:
                break
        if chosen is None:
            return None
        obj, goal = chosen
        if kind == "object":
            goals.append(GoalSpec(kind="object", category=obj.category))
        elif kind == "description":
            goals.append(GoalSpec(kind="description", category=obj.category, instance_id=obj.id, text=obj.description))
        else:
            data, view, fraction = views[obj.id]
            relative = f"{image_dir}/{image_stem(ctx.name)}-{obj.id}.jpg"
            images[relative] = data
            goals.append(
                GoalSpec(kind="image", category=obj.category, instance_id=obj.id, image=relative,
                         view=ViewPose(view.x, view.y, math.degrees(view.yaw)), mask_fraction=fraction)
            )
        previous, previous_object = goal, obj
    first = ctx.goal_field(goals[0].to_goal())
    start = _sample_start(ctx, first, rng, settings.min_geodesic_m)
    if start is None:
        return None
    pose, distance = start
    return Episode(id=f"{ctx.name}-goat-{number:02d}", scene=ctx.reference, start=pose, goals=tuple(goals),
                   start_geodesic_m=distance)


# --------------------------------------------------------------------------------- entry


def generate_episode_set(settings: GenerateSettings, image_dir: str = "images") -> tuple[EpisodeSet, dict[str, bytes]]:
    """The episode set and its image goals' JPEG bytes (keyed by path relative to the JSON)."""
    episodes: list[Episode] = []
    images: dict[str, bytes] = {}
    digests: dict[str, str] = {}
    names: dict[str, str] = {}  # scene name -> reference: ids are made from the name
    for requested in scene_names(settings.scenes):
        if scene_reference(requested) in digests:
            continue  # the same scene asked for twice
        ctx = _open_scene(requested, settings)
        try:
            if names.setdefault(ctx.name, ctx.reference) != ctx.reference:
                raise UserError(f"two scenes are named {ctx.name!r} ({names[ctx.name]}, {requested}); "
                                "episode ids come from scene names: rename one")
            digests[ctx.reference] = ctx.digest
            if settings.task == "objectnav":
                episodes += _objectnav_episodes(ctx, settings)
            else:
                views: dict[str, Any] = {}
                for number in range(settings.episodes_per_scene):
                    episode = _goat_episode(ctx, settings, number, images, image_dir, views)
                    if episode is not None:
                        episodes.append(episode)
        finally:
            close = getattr(ctx.env, "close", None)
            if close:
                close()
    if not episodes:
        raise UserError("no episode could be generated from these scenes (no reachable goal objects?)")
    episodes = _interleave(episodes)
    generator = {
        "seed": settings.seed,
        "per_scene": settings.episodes_per_scene,
        "min_geodesic_m": settings.min_geodesic_m,
        "success_distance_m": settings.success_distance_m,
        "scenes": list(digests),
        "seeded_by": "scene name + content digest",  # the v1 sets lack this: seeded by the name as typed
    }
    if settings.task == "goat":
        generator.update({"subtasks": list(settings.subtasks), "min_hop_m": settings.min_hop_m,
                          "image_distance_m": list(settings.image_distance_m),
                          "min_mask_fraction": settings.min_mask_fraction,
                          "enough_mask_fraction": settings.enough_mask_fraction,
                          "view_candidates": settings.view_candidates, "image_size": list(settings.image_size)})
    episode_set = EpisodeSet(name=settings.name or "episodes", task=settings.task, episodes=tuple(episodes),  # type: ignore[arg-type]
                             scene_digests=digests, generator=generator)
    return episode_set, images


def _interleave(episodes: list[Episode]) -> list[Episode]:
    """Round-robin over scenes (first episode of every scene, then the second, ...), so that the
    first N episodes of a set (`eval --episodes N`) cover every scene."""
    by_scene: dict[str, list[Episode]] = {}
    for episode in episodes:
        by_scene.setdefault(episode.scene, []).append(episode)
    rounds = max(len(v) for v in by_scene.values())
    return [group[k] for k in range(rounds) for group in by_scene.values() if k < len(group)]


def generate_to_file(settings: GenerateSettings, out: str | Path) -> EpisodeSet:
    out = Path(out)
    if not settings.name:
        settings = replace(settings, name=out.stem)
    episode_set, images = generate_episode_set(settings, image_dir=out.stem)
    episode_set = _scene_paths_relative_to(episode_set, out.parent)
    save_episode_set(episode_set, out, images)
    return episode_set


def _scene_paths_relative_to(episode_set: EpisodeSet, folder: Path) -> EpisodeSet:
    """Scene files given as paths are stored relative to the episode file (names stay names)."""
    import os

    def ref(scene: str) -> str:
        if not is_scene_file(scene):
            return scene
        return Path(os.path.relpath(Path(scene).resolve(), folder.resolve())).as_posix()

    episodes = tuple(replace(e, scene=ref(e.scene)) for e in episode_set.episodes)
    digests = {ref(k): v for k, v in episode_set.scene_digests.items()}
    generator = {**episode_set.generator, "scenes": [ref(k) for k in episode_set.generator.get("scenes", ())]}
    return replace(episode_set, episodes=episodes, scene_digests=digests, generator=generator)


# ----------------------------------------------------------------------------- checking


def check_against_scenes(episode_set: EpisodeSet, deep: bool = False) -> list[str]:
    """Raise EpisodeFileError for episodes that cannot run on their scenes; return notes for
    drift that keeps them runnable (a scene changed since generation)."""
    base = Path(episode_set.source).parent if episode_set.source else Path.cwd()
    notes: list[str] = []
    scenes: dict[str, Any] = {}
    for index, episode in enumerate(episode_set.episodes):
        where = f"episodes[{index}]"
        if episode.scene not in scenes:
            try:
                scenes[episode.scene] = resolve_scene(episode.scene, base)
            except UserError as error:
                raise EpisodeFileError(episode_set.source, f"{where}.scene", f"cannot load {episode.scene!r} ({error})") from None
            expected = episode_set.scene_digests.get(episode.scene)
            if expected and expected != scene_digest(scenes[episode.scene]):
                notes.append(f"scene {episode.scene!r} changed since these episodes were generated; "
                             "results are not comparable with earlier runs (regenerate the set)")
        scene = scenes[episode.scene]
        objects = {o.id: o for o in scene.objects}
        categories = {o.category for o in scene.objects}
        for g_index, goal in enumerate(episode.goals):
            field_where = f"{where}.goals[{g_index}]"
            if goal.instance_id is not None:
                obj = objects.get(goal.instance_id)
                if obj is None:
                    raise EpisodeFileError(episode_set.source, f"{field_where}.instance_id",
                                           f"no object {goal.instance_id!r} in scene {episode.scene!r}")
                if obj.category != goal.category:
                    raise EpisodeFileError(episode_set.source, f"{field_where}.category",
                                           f"{goal.instance_id!r} is a {obj.category}, not a {goal.category}")
            elif goal.category not in categories:
                raise EpisodeFileError(episode_set.source, f"{field_where}.category",
                                       f"scene {episode.scene!r} has no {goal.category}")
    if deep:
        notes += _deep_check(episode_set, scenes)
    return notes


def _deep_check(episode_set: EpisodeSet, scenes: dict[str, Any]) -> list[str]:
    notes = []
    envs: dict[str, Any] = {}
    success = float(episode_set.generator.get("success_distance_m", SUCCESS_DISTANCE_M))
    try:
        for index, episode in enumerate(episode_set.episodes):
            env = envs.get(episode.scene) or envs.setdefault(
                episode.scene, build_env(scenes[episode.scene], EpisodeSettings(success_distance_m=success)))
            where = f"episodes[{index}].start"
            if not env.occupancy.is_navigable(episode.start.x, episode.start.y):
                raise EpisodeFileError(episode_set.source, where, "not a navigable pose in its scene")
            distance = float(env.goal_field(episode.goals[0].to_goal()).distance(episode.start.x, episode.start.y))
            if not math.isfinite(distance):
                raise EpisodeFileError(episode_set.source, where, "the first goal is unreachable from it")
            if episode.start_geodesic_m is not None and abs(distance - episode.start_geodesic_m) > 0.05:
                notes.append(f"{episode.id}: shortest path {distance:.2f} m, {episode.start_geodesic_m:.2f} m when generated")
    finally:
        for env in envs.values():
            close = getattr(env, "close", None)
            if close:
                close()
    return notes
