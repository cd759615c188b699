"""Habitat's episode sets -> the product's own `EpisodeSet`, so the resumable `eval` runs them.

Two published layouts are read (gzip or plain JSON, `habitat_files.py`):

- ObjectNav v1/v2 (habitat-lab, HM3D): `episodes[]` with `episode_id`, `scene_id`,
  `start_position` [x, y, z], `start_rotation` [x, y, z, w], `object_category`,
  `info.geodesic_distance`; top-level `goals_by_category` {"SCENEFILE_CATEGORY": [goal]} whose
  goals give the object's `position` (and `object_id`, `view_points`).
- GOAT-Bench: `episodes[]` with the same start fields and `tasks` [[category, kind, object_id
  (, image index)], ...], kind "object" | "description" | "image"; top-level `goals`
  {"SCENEFILE_CATEGORY": [goal]} whose goals give `object_id`, `position`, `lang_desc`,
  `image_goals` (camera poses to render the goal image from).

Poses go through `scenes.habitat_frame` (sim (x, y) = (hx, -hz); yaw = heading + pi/2). Starts
are never moved: one that is not on the navigable floor fails its episode when it runs, with
that reason in the run's episodes.jsonl and summary.json. Habitat's category names map to ours
through the goal resolver's phrases (`scenes.goals.category_of_phrase`: tv_monitor -> tv).
A description goal's instance is the scene object `CATEGORY_OBJECTID` (the mesh-home loader's
id for an HM3D object), else the nearest object of the category to the goal's position.
A GOAT image goal is rendered here from the file's camera (`habitat_images.py`).
What cannot run here is left out with a note, never guessed: an image goal whose object the
view does not show in this home, a description longer than GOAT-Bench's own limit, a category
the home does not have.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Callable

from ..core.build import resolve_scene
from ..errors import UserError
from ..scenes.goals import category_of_phrase
from ..scenes.habitat_frame import position_to_sim, yaw_to_sim
from ..types import Pose2D
from .episode_io import GOAT_SUBTASKS, EpisodeFileError, _short, save_episode_set
from .episode_set import Episode, EpisodeSet, GoalSpec
from .habitat_files import find_scene, read_documents, scene_candidates
from .habitat_goals import FileGoal, goal_position_notes, matching_instance
from .habitat_images import ImageRenderer, image_camera

GOAT_MAX_DESCRIPTION_WORDS = 55  # GOAT-Bench leaves longer descriptions out of its own evaluation
CONVERTED_NAME = "habitat_episodes.json"  # written into the run directory, which eval then reads
IMAGE_DIR = "habitat_images"  # GOAT image goals rendered here, beside the converted file
GOAT_KINDS = ("object", "description", "image")


class _Reader:
    """Typed access to a JSON tree that raises one-line errors with the field's path (by hand: the
    habitat files' shape is theirs; this project's episode files are read through a schema,
    episode_io.py)."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, where: str, problem: str) -> EpisodeFileError:
        return EpisodeFileError(self.source, where, problem)

    def get(self, obj: dict, key: str, where: str, kind: type | tuple, *, required: bool = True, default=None):
        path = f"{where}.{key}" if where else key
        if key not in obj:
            if required:
                raise self.fail(path, "missing")
            return default
        value = obj[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if isinstance(value, bool) and bool not in kinds:
            raise self.fail(path, f"expected {_kind_name(kinds)}, got {value!r}")
        if not isinstance(value, kinds):
            raise self.fail(path, f"expected {_kind_name(kinds)}, got {_short(value)}")
        if isinstance(value, float) and not math.isfinite(value):
            raise self.fail(path, f"expected a finite number, got {value!r}")
        return value


def _kind_name(kinds: tuple) -> str:
    names = {str: "a string", float: "a number", int: "an integer", dict: "an object", list: "a list", bool: "true/false"}
    return " or ".join(names.get(k, k.__name__) for k in kinds)


@dataclass
class Conversion:
    episode_set: EpisodeSet
    task: str
    # episode id -> per subtask, the goal positions the file gives (for checks and tests)
    file_goals: dict[str, list[list[FileGoal]]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    images: dict[str, bytes] = field(default_factory=dict)  # path relative to the converted file -> JPEG
    scenes: dict[str, Any] = field(default_factory=dict)  # resolved scene path -> Scene


SceneLoader = Callable[[str], Any]


def read_habitat_episodes(path: str | os.PathLike, scene_dir: str | os.PathLike,
                          load_scene: SceneLoader = resolve_scene) -> Conversion:
    """Read a habitat ObjectNav or GOAT-Bench file (or split) and convert it."""
    path, scene_dir = Path(path), Path(scene_dir)
    if not scene_dir.is_dir():
        raise UserError(f"--scene-dir: {scene_dir} is not a folder")
    documents = read_documents(path)
    kind = _kind(path, documents)
    converter = _Converter(scene_dir, load_scene, kind)
    try:
        for file, document in documents:
            converter.document(file, document)
    finally:
        converter.renderer.close()
    return converter.finish(path)


def _kind(path: Path, documents: list[tuple[Path, dict]]) -> str:
    for file, document in documents:
        episodes = document.get("episodes")
        if not isinstance(episodes, list):
            raise EpisodeFileError(str(file), "episodes", "missing, or not a list (not a habitat episode file)")
        for episode in episodes:
            if isinstance(episode, dict) and "tasks" in episode:
                return "goat"
            if isinstance(episode, dict) and "object_category" in episode:
                return "objectnav"
    raise EpisodeFileError(str(path), "episodes", "no episode with object_category (ObjectNav) or tasks (GOAT-Bench)")


class _Converter:
    def __init__(self, scene_dir: Path, load_scene: SceneLoader, kind: str):
        self.scene_dir, self.load_scene, self.kind = scene_dir, load_scene, kind
        self.scenes: dict[str, tuple[str, Any]] = {}  # scene_id -> (resolved path, Scene)
        self.episodes: list[Episode] = []
        self.stems: list[str] = []
        self.file_goals: list[list[list[FileGoal]]] = []
        self.left_out: dict[str, list[str]] = {}  # what was left out -> examples (one entry each)
        self.renderer = ImageRenderer()
        self.images: dict[str, bytes] = {}
        self.start_height = 0.0  # habitat's y of the episode being read: its floor
        self.scene_path = ""  # the resolved scene of the episode being read

    def document(self, file: Path, document: dict) -> None:
        read = _Reader(str(file))
        table_key = "goals" if self.kind == "goat" else "goals_by_category"
        table = read.get(document, table_key, "", dict, required=False, default={})
        for index, raw in enumerate(read.get(document, "episodes", "", list)):
            where = f"episodes[{index}]"
            if not isinstance(raw, dict):
                raise read.fail(where, "expected an object")
            self._episode(read, raw, where, table)

    def _episode(self, read: _Reader, raw: dict, where: str, table: dict) -> None:
        episode_id = raw.get("episode_id")
        if not isinstance(episode_id, (str, int)) or isinstance(episode_id, bool) or str(episode_id) == "":
            raise read.fail(f"{where}.episode_id", "missing, or not a string or integer")
        scene_id = read.get(raw, "scene_id", where, str)
        scene_path, scene = self._scene(read, scene_id, f"{where}.scene_id")
        start = _start(read, raw, where)
        self.start_height = float(raw["start_position"][1])
        self.scene_path = scene_path
        if self.kind == "objectnav":
            subtasks = [self._objectnav_goal(read, raw, where, table, scene_id, scene)]
        else:
            subtasks = self._goat_goals(read, raw, where, table, scene_id, scene)
        if not subtasks:
            self._leave_out("GOAT episodes with no subtask this product can run")
            return
        _, high = GOAT_SUBTASKS
        if len(subtasks) > high:
            self._leave_out(f"GOAT subtasks past the {high}th of an episode")
            subtasks = subtasks[:high]
        self.episodes.append(Episode(id=str(episode_id), scene=scene_path, start=start,
                                     goals=tuple(spec for spec, _ in subtasks)))
        self.stems.append(PurePosixPath(scene_id).name)
        self.file_goals.append([goals for _, goals in subtasks])

    def _scene(self, read: _Reader, scene_id: str, where: str) -> tuple[str, Any]:
        if scene_id not in self.scenes:
            try:
                found = find_scene(scene_id, self.scene_dir)
            except ValueError as error:
                raise read.fail(where, str(error)) from None
            if found is None:
                tried = scene_candidates(scene_id, self.scene_dir)
                raise read.fail(where, f"{scene_id!r} not found under {self.scene_dir} "
                                f"(tried {tried[0]} and {len(tried) - 1} more)")
            try:
                self.scenes[scene_id] = (str(found), self.load_scene(str(found)))
            except UserError as error:
                raise read.fail(where, f"cannot load {found} ({error})") from None
        return self.scenes[scene_id]

    def _objectnav_goal(self, read, raw, where, table, scene_id, scene) -> tuple[GoalSpec, list[FileGoal]]:
        raw_category = read.get(raw, "object_category", where, str)
        ours = _ours(scene, raw_category)
        if ours is None:
            raise read.fail(f"{where}.object_category", f"{raw_category!r} is no category of scene "
                            f"{scene.name!r} (it has: {', '.join(sorted({o.category for o in scene.objects}))})")
        goals = _goal_list(read, table, scene_id, raw_category, "goals_by_category")
        return GoalSpec(kind="object", category=ours), [_file_goal(read, g, ours, "goals_by_category") for g in goals]

    def _goat_goals(self, read, raw, where, table, scene_id, scene) -> list[tuple[GoalSpec, list[FileGoal]]]:
        tasks = read.get(raw, "tasks", where, list)
        out = []
        for index, task in enumerate(tasks):
            spot = f"{where}.tasks[{index}]"
            if not isinstance(task, list) or len(task) < 3 or not isinstance(task[0], str) or task[1] not in GOAT_KINDS:
                raise read.fail(spot, f"expected [category, {' | '.join(GOAT_KINDS)}, object_id, ...]")
            converted = self._goat_task(read, task, spot, table, scene_id, scene)
            if converted is not None:
                out.append(converted)
        return out

    def _goat_task(self, read, task, spot, table, scene_id, scene):
        raw_category, kind, object_id = task[0], task[1], str(task[2])
        ours = _ours(scene, raw_category)
        if ours is None:
            self._leave_out("GOAT subtasks whose category the home lacks", raw_category)
            return None
        goals = _goal_list(read, table, scene_id, raw_category, "goals")
        file_goals = [_file_goal(read, g, ours, "goals") for g in goals]
        if kind == "object":
            return GoalSpec(kind="object", category=ours), file_goals
        chosen = [(g, f) for g, f in zip(goals, file_goals) if f.object_id == object_id]
        if not chosen:
            raise read.fail(spot, f"object {object_id!r} is not among the goals of {raw_category!r}")
        if kind == "image":
            return self._image_goal(read, task, spot, scene, ours, *chosen[0])
        text = chosen[0][0].get("lang_desc")
        if not isinstance(text, str) or not text.strip():
            self._leave_out("GOAT description subtasks without a lang_desc")
            return None
        if len(text.split()) > GOAT_MAX_DESCRIPTION_WORDS:
            self._leave_out(f"GOAT descriptions over {GOAT_MAX_DESCRIPTION_WORDS} words (GOAT-Bench leaves them out too)")
            return None
        instance = matching_instance(scene, ours, chosen[0][1])
        if instance is None:
            self._leave_out("GOAT description subtasks whose object is not near any object of its category in the home")
            return None
        spec = GoalSpec(kind="description", category=ours, instance_id=instance.id, text=" ".join(text.split()))
        return spec, [chosen[0][1]]

    def _image_goal(self, read, task, spot, scene, ours, goal: dict, file_goal: FileGoal):
        index = task[3] if len(task) > 3 else 0
        cameras = goal.get("image_goals")
        if not isinstance(index, int) or not isinstance(cameras, list) or not 0 <= index < len(cameras) \
                or not isinstance(cameras[index], dict):
            raise read.fail(spot, f"image goal {index!r} is not among the object's image_goals")
        try:
            view = image_camera(cameras[index], self.start_height)
        except ValueError as error:
            raise read.fail(f"{spot}: image_goals[{index}]", str(error)) from None
        instance = matching_instance(scene, ours, file_goal)
        if instance is None:
            self._leave_out("GOAT image subtasks whose object is not near any object of its category in the home")
            return None
        name = f"{IMAGE_DIR}/{_safe(_stem(Path(self.scene_path).name))}-{_safe(file_goal.object_id)}-{index}.jpg"
        rendered = self.renderer.render(self.scene_path, scene, view, instance.id)
        if rendered is None:
            self._leave_out("GOAT image subtasks whose view does not show their object in this home")
            return None
        self.images[name], fraction = rendered
        spec = GoalSpec(kind="image", category=ours, instance_id=instance.id, image=name, view=view.view(),
                        mask_fraction=fraction)
        return spec, [file_goal]

    def _leave_out(self, what: str, example: str = "") -> None:
        self.left_out.setdefault(what, []).append(example)

    def finish(self, path: Path) -> Conversion:
        if not self.episodes:
            raise EpisodeFileError(str(path), "episodes", "no episode can run here" + _said(self.left_out))
        ids = [episode.id for episode in self.episodes]
        if len(set(ids)) < len(ids):  # one content file per scene, each counting from 0
            self.episodes = [_renamed(e, f"{_stem(s)}_{e.id}") for e, s in zip(self.episodes, self.stems)]
            ids = [episode.id for episode in self.episodes]
            if len(set(ids)) < len(ids):
                raise EpisodeFileError(str(path), "episodes", "episode_id repeats within one scene")
        notes = [f"left out: {len(examples)} {what}{_examples(examples)}" for what, examples in self.left_out.items()]
        notes += goal_position_notes(self.episodes, self.file_goals, dict(self.scenes.values()))
        episode_set = EpisodeSet(
            name=_stem(path.name), task=self.kind, episodes=tuple(self.episodes),  # type: ignore[arg-type]
            generator={"converted_from": "habitat objectnav" if self.kind == "objectnav" else "goat-bench",
                       "file": str(path), "scene_dir": str(self.scene_dir), "notes": notes},
            source=str(path),
        )
        file_goals = {e.id: goals for e, goals in zip(self.episodes, self.file_goals)}
        scenes = {p: scene for p, scene in self.scenes.values()}
        return Conversion(episode_set, self.kind, file_goals, notes, self.images, scenes)


def _start(read: _Reader, raw: dict, where: str) -> Pose2D:
    position = _numbers(read, raw, "start_position", where, 3)
    rotation = _numbers(read, raw, "start_rotation", where, 4)
    try:
        yaw = yaw_to_sim(rotation)
    except ValueError as error:
        raise read.fail(f"{where}.start_rotation", str(error)) from None
    x, y, _ = position_to_sim(position)
    return Pose2D(x, y, yaw)


def _numbers(read: _Reader, raw: dict, key: str, where: str, count: int) -> list[float]:
    values = read.get(raw, key, where, list)
    if len(values) != count or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise read.fail(f"{where}.{key}", f"expected {count} numbers, got {values!r:.60}")
    if not all(math.isfinite(v) for v in values):
        raise read.fail(f"{where}.{key}", "expected finite numbers")
    return [float(v) for v in values]


def _ours(scene, raw_category: str) -> str | None:
    """Our category for a habitat name, when the scene has it (a raw name the resolver does not
    know may still be the category of a mesh home's unmapped objects)."""
    present = {obj.category for obj in scene.objects}
    for candidate in (category_of_phrase(raw_category.replace("_", " ")), raw_category):
        if candidate in present:
            return candidate
    return None


def _goal_list(read: _Reader, table: dict, scene_id: str, raw_category: str, table_key: str) -> list[dict]:
    """The goals of a category in one scene: the table's key is the scene file's name and the
    category, `TEEsavR23oF.basis.glb_chair`."""
    key = f"{PurePosixPath(scene_id).name}_{raw_category}"
    goals = table.get(key, [])
    if not isinstance(goals, list) or not all(isinstance(g, dict) for g in goals):
        raise read.fail(f"{table_key}.{key}", "expected a list of goal objects")
    return goals


def _file_goal(read: _Reader, goal: dict, ours: str, where: str) -> FileGoal:
    position = _numbers(read, goal, "position", where, 3)
    object_id = goal.get("object_id", "")
    return FileGoal(ours, position_to_sim(position), "" if object_id is None else str(object_id))


def _renamed(episode: Episode, new_id: str) -> Episode:
    return Episode(id=new_id, scene=episode.scene, start=episode.start, goals=episode.goals,
                   start_geodesic_m=episode.start_geodesic_m)


def _stem(name: str) -> str:
    for suffix in (".json.gz", ".json", ".basis.glb", ".glb"):
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name


def _safe(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text) or "_"


def _examples(examples: list[str]) -> str:
    named = sorted({e for e in examples if e})
    if not named:
        return ""
    return f" ({', '.join(named[:5])}{', ...' if len(named) > 5 else ''})"


def _said(left_out: dict[str, list[str]]) -> str:
    return "; left out: " + ", ".join(f"{len(e)} {what}" for what, e in left_out.items()) if left_out else ""


def convert_for_run(episode_file: str, scene_dir: str, out_dir: str) -> tuple[Path, Conversion]:
    """Convert into OUT/habitat_episodes.json (the same file for the same input, so the run
    resumes), and return its path for `eval` to read like any episode set."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    conversion = read_habitat_episodes(episode_file, scene_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / CONVERTED_NAME
    save_episode_set(conversion.episode_set, target, images=conversion.images)
    return target, conversion
