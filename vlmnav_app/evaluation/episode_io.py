"""Read, validate and write episode-set files (format: docs/EVALUATION.md).

Every problem becomes one `EpisodeFileError` line naming the file, the field and what is wrong,
for example `episodes/goat_v1.json: episodes[2].goals[4].image: file not found (goat_v1/x.jpg)`.
"""

from __future__ import annotations

import io
import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from ..types import Pose2D
from .episode_set import (
    FORMAT_NAME,
    FORMAT_VERSION,
    GOAL_KINDS,
    TASKS,
    Episode,
    EpisodeSet,
    GoalSpec,
    ViewPose,
    pose_to_json,
)
from ..core.build import resolve_scene
from ..scenes.goals import resolve_goal

TYPED_GOAL = "typed"  # a file-only goal kind: text resolved when the file is read
GOAT_SUBTASKS = (1, 10)  # the file format accepts 1..10; the generator makes 5-10
MAX_IMAGE_BYTES = 2_000_000
MAX_FILE_BYTES = 50_000_000  # checked before reading: the bundled sets are well under 1 MB


class EpisodeFileError(UserError):
    """An episode file that cannot be used: names the file, the field and the problem."""

    def __init__(self, source: str, field: str, problem: str):
        self.source, self.field, self.problem = source, field, problem
        super().__init__(f"{source}: {field}: {problem}" if field else f"{source}: {problem}")


class _Reader:
    """Typed access to a JSON tree that raises one-line errors with the field's path."""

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


def _short(value: Any) -> str:
    text = json.dumps(value) if not isinstance(value, str) else repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def load_episode_set(path: str | os.PathLike, *, load_images: bool = True) -> EpisodeSet:
    """Load and validate an episode file; image goals get their JPEG decoded (RGB uint8)."""
    path = Path(path)
    source = str(path)
    if path.is_dir():
        raise EpisodeFileError(source, "", "is a directory, not an episode file")
    if path.exists() and not path.is_file():  # a device (/dev/zero) would be read forever
        raise EpisodeFileError(source, "", "not a regular file")
    if path.is_file() and path.stat().st_size > MAX_FILE_BYTES:
        raise EpisodeFileError(source, "", f"larger than {MAX_FILE_BYTES // 1_000_000} MB (not an episode file)")
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise EpisodeFileError(source, "", "file not found") from None
    except UnicodeDecodeError:
        raise EpisodeFileError(source, "", "not a text file (expected UTF-8 JSON)") from None
    except OSError as error:
        raise EpisodeFileError(source, "", f"cannot read ({error.strerror or error.__class__.__name__})") from None
    data = parse_json(source, text)
    return parse_episode_set(data, source=source, base_dir=path.parent, load_images=load_images)


def parse_episode_set(data: Any, *, source: str, base_dir: Path, load_images: bool = True) -> EpisodeSet:
    read = _Reader(source)
    if not isinstance(data, dict):
        raise read.fail("", "expected a JSON object at the top level")
    fmt = read.get(data, "format", "", str)
    if fmt != FORMAT_NAME:
        raise read.fail("format", f"expected {FORMAT_NAME!r}, got {fmt!r}")
    version = read.get(data, "version", "", int)
    if version != FORMAT_VERSION:
        raise read.fail("version", f"unsupported version {version} (this build reads {FORMAT_VERSION})")
    task = read.get(data, "task", "", str)
    if task not in TASKS:
        raise read.fail("task", f"expected one of {', '.join(TASKS)}, got {task!r}")
    name = read.get(data, "name", "", str, required=False, default=Path(source).stem)
    digests = read.get(data, "scenes", "", dict, required=False, default={})
    for scene_name, entry in digests.items():
        if not isinstance(entry, dict) or not isinstance(entry.get("digest", ""), str):
            raise read.fail(f"scenes.{scene_name}", "expected an object with a string 'digest'")
    generator = read.get(data, "generator", "", dict, required=False, default={})
    raw_episodes = read.get(data, "episodes", "", list)
    if not raw_episodes:
        raise read.fail("episodes", "the list is empty")
    episodes = []
    seen: set[str] = set()
    scenes = _SceneCache(read, base_dir)
    for index, raw in enumerate(raw_episodes):
        episode = _parse_episode(read, raw, f"episodes[{index}]", task, base_dir, load_images, scenes)
        if episode.id in seen:
            raise read.fail(f"episodes[{index}].id", f"duplicate id {episode.id!r}")
        seen.add(episode.id)
        episodes.append(episode)
    return EpisodeSet(
        name=name,
        task=task,  # type: ignore[arg-type]
        episodes=tuple(episodes),
        scene_digests={k: v.get("digest", "") for k, v in digests.items()},
        generator=generator,
        source=source,
    )


def _parse_pose(read: _Reader, raw: Any, where: str) -> Pose2D:
    if not isinstance(raw, dict):
        raise read.fail(where, f"expected an object with x, y, yaw_deg, got {_short(raw)}")
    x = read.get(raw, "x", where, float)
    y = read.get(raw, "y", where, float)
    yaw_deg = read.get(raw, "yaw_deg", where, float)
    return Pose2D(x, y, math.radians(yaw_deg))


class _SceneCache:
    """Scenes loaded for typed goals only (a file without them loads none)."""

    def __init__(self, read: _Reader, base_dir: Path):
        self.read, self.base_dir = read, base_dir
        self.loaded: dict[str, Any] = {}

    def get(self, name: str, where: str):
        if name not in self.loaded:
            try:
                self.loaded[name] = resolve_scene(name, self.base_dir)
            except UserError as error:
                raise self.read.fail(where, f"cannot load {name!r} ({error})") from None
        return self.loaded[name]


def _parse_episode(read: _Reader, raw: Any, where: str, task: str, base_dir: Path, load_images: bool,
                   scenes: _SceneCache) -> Episode:
    if not isinstance(raw, dict):
        raise read.fail(where, f"expected an object, got {_short(raw)}")
    episode_id = read.get(raw, "id", where, str)
    if not episode_id:
        raise read.fail(f"{where}.id", "must not be empty")
    scene = read.get(raw, "scene", where, str)
    if not scene:
        raise read.fail(f"{where}.scene", "must not be empty")
    start = _parse_pose(read, raw.get("start"), f"{where}.start") if "start" in raw else None
    if start is None:
        raise read.fail(f"{where}.start", "missing")
    raw_goals = read.get(raw, "goals", where, list)
    if task == "objectnav" and len(raw_goals) != 1:
        raise read.fail(f"{where}.goals", f"an objectnav episode has exactly 1 goal, got {len(raw_goals)}")
    low, high = GOAT_SUBTASKS
    if task == "goat" and not low <= len(raw_goals) <= high:
        raise read.fail(f"{where}.goals", f"a goat episode has {low}-{high} goals, got {len(raw_goals)}")
    goals = tuple(
        _parse_typed_goal(read, g, f"{where}.goals[{i}]", task, lambda: scenes.get(scene, f"{where}.scene"))
        if isinstance(g, dict) and g.get("kind") == TYPED_GOAL else
        _parse_goal(read, g, f"{where}.goals[{i}]", task, base_dir, load_images) for i, g in enumerate(raw_goals)
    )
    geodesic = read.get(raw, "start_geodesic_m", where, float, required=False)
    return Episode(id=episode_id, scene=scene, start=start, goals=goals, start_geodesic_m=geodesic)


def _parse_goal(read: _Reader, raw: Any, where: str, task: str, base_dir: Path, load_images: bool) -> GoalSpec:
    if not isinstance(raw, dict):
        raise read.fail(where, f"expected an object, got {_short(raw)}")
    kind = read.get(raw, "kind", where, str)
    if kind not in GOAL_KINDS:
        raise read.fail(f"{where}.kind", f"expected one of {', '.join((*GOAL_KINDS, TYPED_GOAL))}, got {kind!r}")
    if task == "objectnav" and kind != "object":
        raise read.fail(f"{where}.kind", f"objectnav goals are 'object', got {kind!r}")
    category = read.get(raw, "category", where, str)
    if not category:
        raise read.fail(f"{where}.category", "must not be empty")
    instance_id = read.get(raw, "instance_id", where, str, required=kind != "object")
    text = read.get(raw, "text", where, str, required=kind == "description", default="")
    if kind == "description" and not text.strip():
        raise read.fail(f"{where}.text", "a description goal needs a non-empty text")
    image_path = read.get(raw, "image", where, str, required=kind == "image")
    view = _parse_view(read, raw["view"], f"{where}.view") if "view" in raw else None
    mask_fraction = read.get(raw, "mask_fraction", where, float, required=False)
    image_rgb = None
    if kind == "image" and load_images:
        image_rgb = _read_jpeg(read, base_dir, image_path, f"{where}.image")
    return GoalSpec(
        kind=kind,  # type: ignore[arg-type]
        category=category,
        instance_id=instance_id,
        text=text,
        image=image_path,
        view=view,
        mask_fraction=mask_fraction,
        image_rgb=image_rgb,
    )


def _parse_typed_goal(read: _Reader, raw: dict, where: str, task: str, load_scene) -> GoalSpec:
    """A goal as a person types it, resolved on its scene by the console's and `episode`'s
    resolver (vlmnav_app.scenes.goals): a category becomes an object goal, a description one
    aimed at the object it locates; a text that locates nothing is an error at its field."""
    text = read.get(raw, "text", where, str)
    for key in ("category", "instance_id", "image"):
        if key in raw:
            raise read.fail(f"{where}.{key}", f"a {TYPED_GOAL!r} goal is resolved from its text; leave {key} out")
    try:
        resolution = resolve_goal(load_scene(), text)
    except EpisodeFileError:
        raise
    except UserError as error:
        raise read.fail(f"{where}.text", str(error)) from None
    if not resolution.located:
        raise read.fail(f"{where}.text", resolution.problem)
    goal = resolution.goal
    if task == "objectnav" and goal.kind != "object":
        raise read.fail(f"{where}.text", f"an objectnav goal names a category; {text!r} describes one object")
    return GoalSpec(kind=goal.kind, category=goal.category or "", instance_id=goal.instance_id,
                    text=goal.text if goal.kind == "description" else "")


def _parse_view(read: _Reader, raw: Any, where: str) -> ViewPose:
    pose = _parse_pose(read, raw, where)
    return ViewPose(pose.x, pose.y, math.degrees(pose.yaw))


def _read_jpeg(read: _Reader, base_dir: Path, relative: str, where: str) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    if os.path.isabs(relative) or ".." in Path(relative).parts:
        raise read.fail(where, f"must be a path inside the episode file's folder, got {relative!r}")
    file = base_dir / relative
    if not file.is_file():
        raise read.fail(where, f"file not found ({relative})")
    if file.stat().st_size > MAX_IMAGE_BYTES:
        raise read.fail(where, f"image larger than {MAX_IMAGE_BYTES // 1_000_000} MB ({relative})")
    try:
        with Image.open(io.BytesIO(file.read_bytes())) as image:
            return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()
    except (UnidentifiedImageError, OSError, ValueError):
        raise read.fail(where, f"not a readable image ({relative})") from None


# ---------------------------------------------------------------------------------- writing


def goal_to_json(goal: GoalSpec) -> dict:
    out: dict[str, Any] = {"kind": goal.kind, "category": goal.category}
    if goal.instance_id is not None:
        out["instance_id"] = goal.instance_id
    if goal.kind == "description":
        out["text"] = goal.text
    if goal.kind == "image":
        out["image"] = goal.image
        if goal.view is not None:
            out["view"] = {"x": round(goal.view.x, 4), "y": round(goal.view.y, 4), "yaw_deg": round(goal.view.yaw_deg, 3)}
        if goal.mask_fraction is not None:
            out["mask_fraction"] = round(goal.mask_fraction, 4)
    return out


def episode_set_to_json(episode_set: EpisodeSet) -> dict:
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "name": episode_set.name,
        "task": episode_set.task,
        "generator": episode_set.generator,
        "scenes": {name: {"digest": digest} for name, digest in sorted(episode_set.scene_digests.items())},
        "episodes": [
            {
                "id": e.id,
                "scene": e.scene,
                "start": pose_to_json(e.start),
                **({"start_geodesic_m": round(e.start_geodesic_m, 4)} if e.start_geodesic_m is not None else {}),
                "goals": [goal_to_json(g) for g in e.goals],
            }
            for e in episode_set.episodes
        ],
    }


def save_episode_set(episode_set: EpisodeSet, path: str | os.PathLike, images: dict[str, bytes] | None = None) -> None:
    """Write the JSON (and the image goals' JPEG bytes, keyed by relative path) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for relative, data in (images or {}).items():
        file = path.parent / relative
        file.parent.mkdir(parents=True, exist_ok=True)
        file.write_bytes(data)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(episode_set_to_json(episode_set), indent=1) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def parse_json(source: str, text: str):
    """One JSON document, or an EpisodeFileError in one line (never a traceback)."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise EpisodeFileError(source, "", f"not valid JSON (line {error.lineno}: {error.msg})") from None
    except RecursionError:
        raise EpisodeFileError(source, "", "not an episode file: nested too deeply") from None
    except ValueError as error:  # an integer literal with thousands of digits
        raise EpisodeFileError(source, "", f"not valid JSON ({str(error).split(':')[0]})") from None
