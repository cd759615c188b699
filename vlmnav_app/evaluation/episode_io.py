"""Read, validate and write episode-set files (format: docs/EVALUATION.md).

Every problem becomes one `EpisodeFileError` line naming the file, the field and what is wrong,
for example `episodes/goat_v1.json: episodes[2].goals[4].image: file not found (goat_v1/x.jpg)`.

What is checked where. The file's shape is a schema, msgspec structs (`EpisodeFile`,
`EpisodeTable`, `GoalTable`, `PoseTable`) decoded in one `msgspec.convert` of json's dict; its
error is said in this file's words from `file_schema.locate` (the field by its dotted path).
Code checks the rest: the size before reading, the version, the scenes' digests (naming the
scene), which keys each goal kind needs or refuses, finite numbers, the ObjectNav and GOAT goal
counts, unique ids, the image files, typed goals resolved on their scene.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
from pathlib import Path
from typing import Annotated, Any, Literal, cast, get_args, get_origin

import msgspec
import numpy as np
from msgspec import UNSET, Meta, Struct, UnsetType
from msgspec.inspect import StructType

from ..errors import UserError
from ..file_schema import MISSING, UNKNOWN, key_type, locate
from ..types import GoalKind, Pose2D
from .episode_set import (
    FORMAT_NAME,
    FORMAT_VERSION,
    Episode,
    EpisodeSet,
    GoalSpec,
    Task,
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


# -- the file's shape (what is checked where: the module's docstring) ------------------------------
# msgspec.convert is strict: no "5" for 5, no 1 for true; an int is taken as a float. UNSET: the
# key is not in the file. A Meta's description is what an error says the value must be.

NonEmpty = Annotated[str, Meta(min_length=1)]


class PoseTable(Struct, forbid_unknown_fields=True):
    x: float
    y: float
    yaw_deg: float


Pose = Annotated[PoseTable, Meta(description="an object with x, y, yaw_deg")]


class GoalTable(Struct, forbid_unknown_fields=True):
    kind: GoalKind | Literal["typed"]
    category: NonEmpty | UnsetType = UNSET  # every kind but typed
    instance_id: str | UnsetType = UNSET  # description and image goals
    text: str | UnsetType = UNSET  # description and typed goals
    image: str | UnsetType = UNSET  # image goals
    view: Pose | UnsetType = UNSET
    mask_fraction: float | UnsetType = UNSET


class EpisodeTable(Struct, forbid_unknown_fields=True):
    id: NonEmpty
    scene: NonEmpty
    start: Pose
    goals: list[GoalTable]
    start_geodesic_m: float | UnsetType = UNSET


class EpisodeFile(Struct, forbid_unknown_fields=True):
    format: Literal["vlmnav-episodes"]  # FORMAT_NAME
    version: int
    task: Task
    episodes: Annotated[list[EpisodeTable], Meta(min_length=1)]
    name: str | UnsetType = UNSET  # UNSET: the file's stem
    scenes: dict[str, Any] = {}  # scene -> {"digest": str}: checked by code, naming the scene
    generator: dict[str, Any] = {}


TYPE_WORDS = {"str": "a string", "float": "a number", "int": "an integer", "object": "an object", "array": "a list",
              "bool": "true/false"}
EXPECTED = re.compile(r"Expected `(\w+)`")


def _schema_error(source: str, error: msgspec.ValidationError, data: dict) -> EpisodeFileError:
    """msgspec's error in this file's words: `episodes[0].start.x: expected a number, got 'left'`."""
    at = locate(error, EpisodeFile)
    if at.text.startswith(UNKNOWN):
        allowed = ", ".join(f.name for f in at.table.fields)
        return EpisodeFileError(source, at.dotted, f"unknown key {at.text[len(UNKNOWN):-1]!r} (allowed: {allowed})")
    if at.text.startswith(MISSING):
        return EpisodeFileError(source, at.dotted, "missing")
    value = at.value_in(data)
    got = _short(value)
    info, description = key_type(at.table, at.key) if at.key else (at.table, None)  # no key: a list's table
    if at.text.startswith("Invalid enum value"):  # a Literal's values in the schema's order (inspect sorts them)
        values = _literal_values(next(f.type for f in msgspec.structs.fields(at.table.cls) if f.name == at.key))
        allowed = repr(values[0]) if len(values) == 1 else f"one of {', '.join(values)}"
        return EpisodeFileError(source, at.dotted, f"expected {allowed}, got {got}")
    if "length >= 1" in at.text:
        return EpisodeFileError(source, at.dotted, "must not be empty" if isinstance(value, str) else "the list is empty")
    if at.text.startswith("Number out of range"):  # an integer too large for a float
        return EpisodeFileError(source, at.dotted, f"expected a finite number, got {got}")
    expected = EXPECTED.match(at.text)
    name = expected[1] if expected else ""
    kind = description or TYPE_WORDS.get(name, name or "another value")
    if isinstance(value, bool) and not isinstance(info, StructType):  # as the reader always said them: True
        got = repr(value)  # where a value was wanted, true where a table was
    return EpisodeFileError(source, at.dotted, f"expected {kind}, got {got}")


def _literal_values(annotation: Any) -> tuple[str, ...]:
    """The values of the Literals in a field's annotation, in the order written."""
    if get_origin(annotation) is Literal:
        return get_args(annotation)
    return tuple(value for arg in get_args(annotation) for value in _literal_values(arg))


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
    if not isinstance(data, dict):
        raise EpisodeFileError(source, "", "expected a JSON object at the top level")
    version = data.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version != FORMAT_VERSION:
        # before the schema: a later version's new keys would otherwise be named as unknown
        raise EpisodeFileError(source, "version", f"unsupported version {version} (this build reads {FORMAT_VERSION})")
    try:
        file = msgspec.convert(data, EpisodeFile)  # strict: no "5" for 5, no 1 for true
    except msgspec.ValidationError as error:
        raise _schema_error(source, error, data) from None
    for scene_name, entry in file.scenes.items():
        if not isinstance(entry, dict) or not isinstance(entry.get("digest", ""), str):
            raise EpisodeFileError(source, f"scenes.{scene_name}", "expected an object with a string 'digest'")
    episodes = []
    seen: set[str] = set()
    scenes = _SceneCache(source, base_dir)
    for index, raw in enumerate(file.episodes):
        episode = _episode(source, raw, f"episodes[{index}]", file.task, base_dir, load_images, scenes)
        if episode.id in seen:
            raise EpisodeFileError(source, f"episodes[{index}].id", f"duplicate id {episode.id!r}")
        seen.add(episode.id)
        episodes.append(episode)
    return EpisodeSet(
        name=Path(source).stem if file.name is UNSET else file.name,
        task=file.task,
        episodes=tuple(episodes),
        scene_digests={k: v.get("digest", "") for k, v in file.scenes.items()},
        generator=file.generator,
        source=source,
    )


def _finite(source: str, value: float, where: str) -> float:
    if not math.isfinite(value):
        raise EpisodeFileError(source, where, f"expected a finite number, got {value!r}")
    return value


def _pose(source: str, raw: PoseTable, where: str) -> tuple[float, float, float]:
    return (_finite(source, raw.x, f"{where}.x"), _finite(source, raw.y, f"{where}.y"),
            _finite(source, raw.yaw_deg, f"{where}.yaw_deg"))


def _view(source: str, raw: PoseTable, where: str) -> ViewPose:
    """Its yaw through radians and back, as the reader always did (42.352 is 42.352000000000004):
    the loaded views compare equal to those loaded before."""
    x, y, yaw_deg = _pose(source, raw, where)
    return ViewPose(x, y, math.degrees(math.radians(yaw_deg)))


class _SceneCache:
    """Scenes loaded for typed goals only (a file without them loads none)."""

    def __init__(self, source: str, base_dir: Path):
        self.source, self.base_dir = source, base_dir
        self.loaded: dict[str, Any] = {}

    def get(self, name: str, where: str):
        if name not in self.loaded:
            try:
                self.loaded[name] = resolve_scene(name, self.base_dir)
            except UserError as error:
                raise EpisodeFileError(self.source, where, f"cannot load {name!r} ({error})") from None
        return self.loaded[name]


def _episode(source: str, raw: EpisodeTable, where: str, task: str, base_dir: Path, load_images: bool,
             scenes: _SceneCache) -> Episode:
    x, y, yaw_deg = _pose(source, raw.start, f"{where}.start")
    count = len(raw.goals)
    if task == "objectnav" and count != 1:
        raise EpisodeFileError(source, f"{where}.goals", f"an objectnav episode has exactly 1 goal, got {count}")
    low, high = GOAT_SUBTASKS
    if task == "goat" and not low <= count <= high:
        raise EpisodeFileError(source, f"{where}.goals", f"a goat episode has {low}-{high} goals, got {count}")
    goals = tuple(
        _typed_goal(source, g, f"{where}.goals[{i}]", task, lambda: scenes.get(raw.scene, f"{where}.scene"))
        if g.kind == TYPED_GOAL else
        _goal(source, g, f"{where}.goals[{i}]", task, base_dir, load_images) for i, g in enumerate(raw.goals)
    )
    geodesic = None if raw.start_geodesic_m is UNSET else _finite(source, raw.start_geodesic_m, f"{where}.start_geodesic_m")
    return Episode(id=raw.id, scene=raw.scene, start=Pose2D(x, y, math.radians(yaw_deg)), goals=goals,
                   start_geodesic_m=geodesic)


def _goal(source: str, raw: GoalTable, where: str, task: str, base_dir: Path, load_images: bool) -> GoalSpec:
    """A stored goal: the keys its kind needs (the schema has checked each one's type)."""
    if task == "objectnav" and raw.kind != "object":
        raise EpisodeFileError(source, f"{where}.kind", f"objectnav goals are 'object', got {raw.kind!r}")
    needed = {"object": ("category",), "description": ("category", "instance_id", "text"),
              "image": ("category", "instance_id", "image")}[raw.kind]
    for key in needed:
        if getattr(raw, key) is UNSET:
            raise EpisodeFileError(source, f"{where}.{key}", "missing")
    text = "" if raw.text is UNSET else raw.text
    if raw.kind == "description" and not text.strip():
        raise EpisodeFileError(source, f"{where}.text", "a description goal needs a non-empty text")
    view = None if raw.view is UNSET else _view(source, raw.view, f"{where}.view")
    mask = None if raw.mask_fraction is UNSET else _finite(source, raw.mask_fraction, f"{where}.mask_fraction")
    image_path = None if raw.image is UNSET else raw.image
    image_rgb = None
    if raw.kind == "image" and load_images:
        image_rgb = _read_jpeg(source, base_dir, cast(str, image_path), f"{where}.image")
    return GoalSpec(
        kind=cast(GoalKind, raw.kind),  # not "typed": those are _typed_goal's
        category=cast(str, raw.category),
        instance_id=None if raw.instance_id is UNSET else raw.instance_id,
        text=text,
        image=image_path,
        view=view,
        mask_fraction=mask,
        image_rgb=image_rgb,
    )


def _typed_goal(source: str, raw: GoalTable, where: str, task: str, load_scene) -> GoalSpec:
    """A goal as a person types it, resolved on its scene by the console's and `episode`'s
    resolver (vlmnav_app.scenes.goals): a category becomes an object goal, a description one
    aimed at the object it locates; a text that locates nothing is an error at its field."""
    if raw.text is UNSET:
        raise EpisodeFileError(source, f"{where}.text", "missing")
    text = raw.text
    for key in ("category", "instance_id", "image"):
        if getattr(raw, key) is not UNSET:
            raise EpisodeFileError(source, f"{where}.{key}",
                                   f"a {TYPED_GOAL!r} goal is resolved from its text; leave {key} out")
    try:
        resolution = resolve_goal(load_scene(), text)
    except EpisodeFileError:
        raise
    except UserError as error:
        raise EpisodeFileError(source, f"{where}.text", str(error)) from None
    if not resolution.located:
        raise EpisodeFileError(source, f"{where}.text", resolution.problem)
    goal = resolution.goal
    if task == "objectnav" and goal.kind != "object":
        raise EpisodeFileError(source, f"{where}.text", f"an objectnav goal names a category; {text!r} describes one object")
    return GoalSpec(kind=goal.kind, category=goal.category or "", instance_id=goal.instance_id,
                    text=goal.text if goal.kind == "description" else "")


def _read_jpeg(source: str, base_dir: Path, relative: str, where: str) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError

    if os.path.isabs(relative) or ".." in Path(relative).parts:
        raise EpisodeFileError(source, where, f"must be a path inside the episode file's folder, got {relative!r}")
    file = base_dir / relative
    if not file.is_file():
        raise EpisodeFileError(source, where, f"file not found ({relative})")
    if file.stat().st_size > MAX_IMAGE_BYTES:
        raise EpisodeFileError(source, where, f"image larger than {MAX_IMAGE_BYTES // 1_000_000} MB ({relative})")
    try:
        with Image.open(io.BytesIO(file.read_bytes())) as image:
            return np.asarray(image.convert("RGB"), dtype=np.uint8).copy()
    except (UnidentifiedImageError, OSError, ValueError):
        raise EpisodeFileError(source, where, f"not a readable image ({relative})") from None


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
