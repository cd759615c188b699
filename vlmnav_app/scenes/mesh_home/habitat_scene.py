"""Habitat scene instances (HSSD, ReplicaCAD): `NAME.scene_instance.json` -> a `ScenePlan`, every
mesh to read and where it goes, before any mesh is read (docs/SCENES.md, "Bring your own home").

The published layout (habitat-sim's scene-dataset metadata):

    ROOT/NAME.scene_dataset_config.json   found by walking up from the scene instance's folder
        {"stages":  {"paths": {".json": ["stages"]}, "default_attributes": {...}},
         "objects": {"paths": {".json": ["objects/*", "objects/decomposed/*"]}},
         "scene_instances": {"paths": {".json": ["scenes"]},
                             "default_attributes": {"semantic_scene_instance": "KEY"}},
         "semantic_scene_descriptor_instances": {"KEY": "semantics/lexicon.json"}}
    .../S.stage_config.json    {"render_asset": "S.glb", "up": [0, 1, 0], "front": [0, 0, -1], "scale": ...}
    .../O.object_config.json   {"render_asset": "O.glb", "scale": ..., "COM": ..., "semantic_id": 7}
    .../NAME.scene_instance.json
        {"stage_instance": {"template_name": "stages/S"},
         "translation_origin": "asset_local" | "COM",
         "object_instances": [{"template_name": "objects/O", "translation": [x, y, z],
                               "rotation": [w, x, y, z], "non_uniform_scale": [sx, sy, sz],
                               "uniform_scale": s, "translation_origin": ..., "motion_type": "STATIC"}],
         "articulated_object_instances": [...], "default_lighting": "..."}

A path entry is a folder (its configs of that kind), a folder pattern with `*`, or one config
file, relative to the dataset config. A template name resolves as habitat resolves it: to the
config whose path (less `.object_config.json`) ends with the name, else whose file stem is the
name's last part, else whose path contains the name.

Placement, in habitat's world frame (Y-up, metres): a mesh point p (its own file frame, turned by
the config's up/front into habitat's local frame F, y up and -z front) lands at
`t + R(q) S (F p - c)`: S the instance's scale times the config's, R the instance's rotation
(quaternion [w, x, y, z]), t its translation, c zero for "asset_local" (habitat's default) or,
for "COM", the config's "COM" or else the centre of the mesh's bounding box (habitat's rule:
the translation places the centre of mass).

Categories, first found: the dataset's semantic lexicon (`{"classes": [{"name", "id"}]}`) by the
instance's or the config's `semantic_id`; the dataset's `semantics/objects.csv` (HSSD: `id` the
template name, `main_category` / `name`); the config's own `category` / `semantic_class` (or under
`user_defined`); the template's stem with digits and underscores dropped ("couch_2" -> "couch").
Articulated objects, lighting and physics properties are not read (a note says how many
articulated objects were left out).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import SceneError
from ..primitive import triple
from .limits import MeshLimits

SCENE_INSTANCE_SUFFIX = ".scene_instance.json"
DATASET_SUFFIX = ".scene_dataset_config.json"
STAGE_SUFFIX = ".stage_config.json"
OBJECT_SUFFIX = ".object_config.json"
MESH_SUFFIXES = (".glb", ".gltf", ".obj", ".ply")
MAX_JSON_BYTES = 50_000_000  # a scene instance, a config, a lexicon or the objects table
MAX_INDEXED_CONFIGS = 200_000  # configs listed under a dataset's paths (HSSD: about 18,000)
DATASET_SEARCH_LEVELS = 4  # folders above the scene instance's searched for the dataset config
HABITAT_UP, HABITAT_FRONT = (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)
ORIGINS = {"asset_local": "asset_local", "com": "COM"}
_HASH = re.compile(r"[0-9a-f]{16,}")


@dataclass(frozen=True)
class Placement:
    """One mesh in the scene: `index` is its place in `object_instances` (-1: the stage)."""

    index: int
    template: str
    mesh: Path
    frame: tuple[float, ...]  # 3x3 row-major: the mesh file's frame -> habitat local (up +y, front -z)
    scale: tuple[float, float, float]
    rotation: tuple[float, float, float, float]  # unit quaternion w, x, y, z
    translation: tuple[float, float, float]
    origin: str  # "asset_local" or "COM"
    com: tuple[float, float, float] | None  # the config's COM (habitat local frame), else the box centre
    raw_category: str = ""

    def matrix(self) -> np.ndarray:
        """3x3: habitat local (after `frame`, before the COM shift) -> world, scale included."""
        return rotation_matrix(self.rotation) @ np.diag(self.scale)


@dataclass(frozen=True)
class ScenePlan:
    name: str
    source: Path
    stage: Placement | None
    objects: tuple[Placement, ...]
    files: tuple[Path, ...]  # every file read to make the plan (configs, lexicon, table), sorted
    notes: tuple[str, ...] = ()

    @property
    def meshes(self) -> tuple[Path, ...]:
        placements = ([self.stage] if self.stage else []) + list(self.objects)
        return tuple(sorted({p.mesh for p in placements}))


def rotation_matrix(wxyz) -> np.ndarray:
    w, x, y, z = wxyz
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def read_plan(path: Path, limits: MeshLimits) -> ScenePlan:
    """The plan of the scene instance at `path`; SceneError (one line) for anything malformed."""
    try:
        return _read_plan(path, limits)
    except SceneError:
        raise
    except (AttributeError, TypeError, KeyError, ValueError, IndexError, OSError) as error:  # a shape not foreseen
        raise SceneError(str(path), "file", f"malformed habitat scene data ({type(error).__name__}: "
                         f"{str(error).splitlines()[0][:160] if str(error) else 'no message'})") from None


def _read_plan(path: Path, limits: MeshLimits) -> ScenePlan:
    source = str(path)
    reading = _Reading()
    scene = reading.json(path)
    if not isinstance(scene, dict):
        raise SceneError(source, "file", "the top level is not an object (habitat scene instance)")
    dataset_path = find_dataset_config(path)
    dataset = reading.json(dataset_path)
    if not isinstance(dataset, dict):
        raise SceneError(str(dataset_path), "file", "the top level is not an object (habitat scene dataset config)")
    root = dataset_path.parent
    items = scene.get("object_instances", [])
    if not isinstance(items, list):
        raise SceneError(source, "object_instances", "not a list")
    if len(items) > limits.max_instances:
        raise SceneError(source, "object_instances", f"{len(items)} instances; at most {limits.max_instances}")
    default_origin = _origin(scene.get("translation_origin"), "translation_origin", source, "asset_local")
    stages = _Index(root, dataset, "stages", STAGE_SUFFIX, reading, str(dataset_path))
    objects = _Index(root, dataset, "objects", OBJECT_SUFFIX, reading, str(dataset_path))
    semantics = _Semantics(root, dataset, scene, reading, str(dataset_path))
    stage_item = scene.get("stage_instance")
    if not isinstance(stage_item, dict) or not isinstance(stage_item.get("template_name"), str):
        raise SceneError(source, "stage_instance.template_name", "missing (expected {\"template_name\": \"stages/NAME\"})")
    notes = []
    stage = None
    if stage_item["template_name"].strip().upper() == "NONE":
        notes.append("the scene instance names no stage (template NONE): the home is its objects alone")
    else:
        stage = _placement(-1, stage_item, "stage_instance", stages, source, "asset_local", None)
    placed = []
    for index, item in enumerate(items):
        where = f"object_instances[{index}]"
        if not isinstance(item, dict):
            raise SceneError(source, where, "not an object")
        placed.append(_placement(index, item, where, objects, source, default_origin, semantics))
    articulated = scene.get("articulated_object_instances") or []
    if isinstance(articulated, list) and articulated:
        notes.append(f"{len(articulated)} articulated objects (articulated_object_instances) are not loaded: "
                     "the home is static, its doors and drawers are where the meshes put them")
    unnamed = sum(1 for p in placed if not p.raw_category)
    if unnamed:
        notes.append(f"{unnamed} object instances have no category (no lexicon or table entry, a hashed "
                     "template name): they are structure, not goals")
    name = path.name[: -len(SCENE_INSTANCE_SUFFIX)] if path.name.lower().endswith(SCENE_INSTANCE_SUFFIX) else path.stem
    return ScenePlan(name, path, stage, tuple(placed), tuple(sorted(reading.read)), tuple(notes))


def find_dataset_config(path: Path) -> Path:
    """The `*.scene_dataset_config.json` in the scene instance's folder or one above it; of
    several in one folder, the one whose scene_instances paths hold the scene's folder."""
    folder = path.resolve().parent
    for level in range(DATASET_SEARCH_LEVELS + 1):
        candidates = sorted(folder.glob(f"*{DATASET_SUFFIX}"))
        if candidates:
            return _best_dataset(candidates, folder, path.resolve().parent)
        if folder.parent == folder:
            break
        folder = folder.parent
    raise SceneError(str(path), "scene dataset", f"no *{DATASET_SUFFIX} in its folder or the {DATASET_SEARCH_LEVELS} "
                     "above it (habitat's layout: the dataset config at the dataset's root)")


def _best_dataset(candidates: list[Path], root: Path, scene_folder: Path) -> Path:
    if len(candidates) == 1:
        return candidates[0]
    for candidate in candidates:
        try:
            data = json.loads(candidate.read_text(encoding="utf-8"))
            entries = data["scene_instances"]["paths"][".json"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        for entry in entries if isinstance(entries, list) else []:
            if isinstance(entry, str) and any(p == scene_folder for p in _expand(root, entry)):
                return candidate
    return candidates[0]


class _Reading:
    """Reads JSON files once each and remembers every file read (for the content digest)."""

    def __init__(self):
        self.read: set[Path] = set()
        self._cache: dict[Path, Any] = {}

    def json(self, path: Path) -> Any:
        if path in self._cache:
            return self._cache[path]
        data = _parse(self.text(path), str(path))
        self._cache[path] = data
        return data

    def text(self, path: Path) -> str:
        source = str(path)
        try:
            size = path.stat().st_size
            if size > MAX_JSON_BYTES:
                raise SceneError(source, "file", f"{size} bytes; at most {MAX_JSON_BYTES} are read")
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            raise SceneError(source, "file", "not found") from None
        except (OSError, UnicodeDecodeError) as error:
            raise SceneError(source, "file", f"cannot be read ({type(error).__name__})") from None
        self.read.add(path)
        return text


def _parse(text: str, source: str) -> Any:
    """The JSON decode of scenes/loader.py's `_decode_json`, in this reader's words."""
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise SceneError(source, "file", f"not JSON ({error})") from None
    except RecursionError:
        raise SceneError(source, "file", "not JSON (nested too deeply)") from None
    except ValueError as error:  # an integer literal with thousands of digits, as loader.py says
        raise SceneError(source, "file", f"not JSON ({str(error).split(':')[0]})") from None


def _expand(root: Path, entry: str) -> list[Path]:
    if "**" in entry or Path(entry).is_absolute() or "://" in entry:
        return []
    if any(ch in entry for ch in "*?["):
        return sorted(root.glob(entry.rstrip("/")))
    candidate = root / entry
    return [candidate] if candidate.exists() else []


class _Index:
    """The configs of one kind ("stages", "objects") the dataset config lists, by template name."""

    def __init__(self, root: Path, dataset: dict, kind: str, suffix: str, reading: _Reading, source: str):
        self.root, self.kind, self.suffix, self.reading, self.source = root, kind, suffix, reading, source
        section = dataset.get(kind) or {}
        if not isinstance(section, dict):
            raise SceneError(source, kind, "not an object")
        defaults = section.get("default_attributes") or {}
        self.defaults = defaults if isinstance(defaults, dict) else {}
        paths = (section.get("paths") or {}).get(".json", []) if isinstance(section.get("paths") or {}, dict) else []
        if not isinstance(paths, list):
            raise SceneError(source, f"{kind}.paths", "not a list")
        self.entries = [p for p in paths if isinstance(p, str)]
        found: list[Path] = []
        for entry in self.entries:
            for match in _expand(root, entry):
                if match.is_dir():
                    found.extend(sorted(match.glob(f"*{suffix}")))
                elif match.name.lower().endswith(suffix):
                    found.append(match)
                if len(found) > MAX_INDEXED_CONFIGS:
                    raise SceneError(source, f"{kind}.paths", f"more than {MAX_INDEXED_CONFIGS} configs listed")
        self.handles: dict[str, Path] = {}
        self.stems: dict[str, list[Path]] = {}
        for path in found:
            handle = self._handle(path)
            self.handles.setdefault(handle, path)
            self.stems.setdefault(handle.rsplit("/", 1)[-1], []).append(path)

    def _handle(self, path: Path) -> str:
        try:
            relative = path.relative_to(self.root).as_posix()
        except ValueError:
            relative = path.as_posix()
        return relative[: -len(self.suffix)]

    def resolve(self, template: str, where: str, source: str) -> Path:
        name = template.strip().replace("\\", "/").strip("/")
        if name.lower().endswith(self.suffix):
            name = name[: -len(self.suffix)]
        if name in self.handles:
            return self.handles[name]
        same_stem = self.stems.get(name.rsplit("/", 1)[-1], [])
        ending = [p for p in same_stem if self._handle(p).endswith("/" + name)] or same_stem
        if not ending and name:  # habitat's last resort: a handle containing the name
            ending = [p for h, p in self.handles.items() if name in h]
        if not ending:
            listed = ", ".join(self.entries) or "none"
            raise SceneError(source, f"{where}.template_name", f"{template!r} resolves to no {self.suffix} under the "
                             f"dataset's {self.kind} paths ({listed})")
        return min(ending, key=lambda p: (len(p.as_posix()), p.as_posix()))

    def config(self, path: Path) -> dict:
        data = self.reading.json(path)
        if not isinstance(data, dict):
            raise SceneError(str(path), "file", "the top level is not an object")
        return {**self.defaults, **data}


class _Semantics:
    """The dataset's semantic lexicon (id -> class name) and HSSD's objects table (template -> name)."""

    def __init__(self, root: Path, dataset: dict, scene: dict, reading: _Reading, source: str):
        self.classes: dict[int, str] = {}
        self.table: dict[str, str] = {}
        lexicon = self._lexicon_path(root, dataset, scene)
        if lexicon is not None:
            self.classes = _read_lexicon(reading.json(lexicon), str(lexicon))
        table = root / "semantics" / "objects.csv"
        if table.is_file():
            self.table = _read_table(reading.text(table), str(table))

    @staticmethod
    def _lexicon_path(root: Path, dataset: dict, scene: dict) -> Path | None:
        """The lexicon the scene names (`semantic_scene_instance`, else the dataset's default),
        else any the dataset lists, else `semantics/*semantic_lexicon*.json`; a region file
        (`*.semantic_config.json`) is not a lexicon."""
        key = scene.get("semantic_scene_instance")
        if key is None:
            instances = dataset.get("scene_instances")
            defaults = instances.get("default_attributes") if isinstance(instances, dict) else None
            key = defaults.get("semantic_scene_instance") if isinstance(defaults, dict) else None
        descriptors = dataset.get("semantic_scene_descriptor_instances") or {}
        candidates: list[Path] = []
        if isinstance(descriptors, dict) and isinstance(descriptors.get("paths"), dict):
            entries = descriptors["paths"].get(".json", [])
            for entry in entries if isinstance(entries, list) else []:
                for match in _expand(root, entry) if isinstance(entry, str) else []:
                    candidates += sorted(match.glob("*.json")) if match.is_dir() else [match]
            candidates.sort(key=lambda p: p.name[: -len(".json")] != key)
        elif isinstance(descriptors, dict):
            values = [descriptors[key]] if isinstance(key, str) and isinstance(descriptors.get(key), str) else []
            candidates += [root / v for v in values + [v for v in descriptors.values() if isinstance(v, str)]]
        if (root / "semantics").is_dir():
            candidates += sorted((root / "semantics").glob("*semantic_lexicon*.json"))
        for candidate in candidates:
            name = candidate.name.lower()
            if candidate.is_file() and name.endswith(".json") and not name.endswith(".semantic_config.json"):
                return candidate
        return None

    def category(self, template: str, semantic_id: int | None, config: dict) -> str:
        if semantic_id is not None and semantic_id in self.classes:
            return self.classes[semantic_id]
        stem = template.replace("\\", "/").rsplit("/", 1)[-1]
        for key in (stem, stem.split("_part_")[0]):
            if key in self.table:
                return self.table[key]
        user_defined = config.get("user_defined")
        for holder in (config, user_defined if isinstance(user_defined, dict) else {}):
            for key in ("category", "semantic_class", "class_name", "object_category"):
                value = holder.get(key)
                if isinstance(value, str) and value.strip():
                    return _words(value)
        return stem_category(stem)


def stem_category(stem: str) -> str:
    """"couch_2" -> "couch", "tv_monitor" -> "tv monitor"; a hashed name ("2217a6...") -> ""."""
    if _HASH.fullmatch(stem.split("_part_")[0].lower()):
        return ""
    return _words(re.sub(r"[0-9]+", " ", stem))


def _words(text: str) -> str:
    return " ".join(re.sub(r"[_\-.]+", " ", text).split()).lower()[:80]


def _read_lexicon(data: Any, source: str) -> dict[int, str]:
    classes = data.get("classes") if isinstance(data, dict) else None
    if not isinstance(classes, list):
        raise SceneError(source, "classes", "missing or not a list (a semantic lexicon: {\"classes\": [{\"name\", \"id\"}]})")
    result = {}
    for index, item in enumerate(classes):
        if not isinstance(item, dict) or not isinstance(item.get("id"), int) or not isinstance(item.get("name"), str):
            raise SceneError(source, f"classes[{index}]", "expected {\"name\": TEXT, \"id\": INTEGER}")
        result[item["id"]] = _words(item["name"])
    return result


def _read_table(text: str, source: str) -> dict[str, str]:
    rows = csv.reader(io.StringIO(text))
    header = [h.strip().lower() for h in next(rows, [])]
    if "id" not in header:
        raise SceneError(source, "header", "no 'id' column (HSSD's semantics/objects.csv: id,...,main_category,...)")
    key = header.index("id")
    columns = [header.index(c) for c in ("main_category", "category", "name", "wnsynsetkey") if c in header]
    if not columns:
        raise SceneError(source, "header", "no main_category, category, name or wnsynsetkey column")
    table = {}
    for row in rows:
        if len(row) <= key or not row[key].strip():
            continue
        for column in columns:
            value = row[column].strip() if column < len(row) else ""
            if header[column] == "wnsynsetkey":
                value = value.split(".")[0]  # "chair.n.01" -> "chair"
            if value:
                table[row[key].strip()] = _words(value)
                break
    return table


def _placement(index: int, item: dict, where: str, configs: _Index, source: str, default_origin: str,
               semantics: _Semantics | None) -> Placement:
    template = item.get("template_name")
    if not isinstance(template, str) or not template.strip():
        raise SceneError(source, f"{where}.template_name", "missing or not text")
    config_path = configs.resolve(template, where, source)
    config = configs.config(config_path)
    config_source = str(config_path)
    asset = config.get("render_asset")
    if not isinstance(asset, str) or not asset.strip():
        raise SceneError(config_source, "render_asset", "missing or not text")
    mesh = (config_path.parent / asset)
    if "://" in asset or not mesh.is_file():
        raise SceneError(config_source, "render_asset", f"{asset!r} is missing (looked beside the config)")
    if not mesh.name.lower().endswith(MESH_SUFFIXES):
        raise SceneError(config_source, "render_asset", f"{asset!r}: only {', '.join(MESH_SUFFIXES)} are read")
    frame = _frame(config, config_source)
    scale = np.asarray(_vector(config.get("scale", [1, 1, 1]), 3, "scale", config_source))
    units = _vector([config.get("units_to_meters", 1.0)], 1, "units_to_meters", config_source)[0]
    scale = scale * units * np.asarray(_vector(item.get("non_uniform_scale", [1, 1, 1]), 3,
                                               f"{where}.non_uniform_scale", source))
    scale = scale * _vector([item.get("uniform_scale", 1.0)], 1, f"{where}.uniform_scale", source)[0]
    if np.any(np.abs(scale) < 1e-6):
        raise SceneError(source, f"{where}", "a scale of zero")
    rotation = _quaternion(item.get("rotation", [1, 0, 0, 0]), f"{where}.rotation", source)
    translation = _vector(item.get("translation", [0, 0, 0]), 3, f"{where}.translation", source)
    origin = _origin(item.get("translation_origin"), f"{where}.translation_origin", source, default_origin)
    com = config.get("COM")
    com = tuple(_vector(com, 3, "COM", config_source)) if com is not None else None
    raw = ""
    if semantics is not None:
        semantic_id = item.get("semantic_id", config.get("semantic_id"))
        semantic_id = semantic_id if isinstance(semantic_id, int) and not isinstance(semantic_id, bool) else None
        raw = semantics.category(template, semantic_id, config)
    return Placement(index, template, mesh, tuple(frame.ravel().tolist()), triple(float(v) for v in scale), rotation,
                     triple(translation), origin, com, raw)


def _frame(config: dict, source: str) -> np.ndarray:
    """The rotation taking the asset's own (up, front) to habitat's (+y, -z)."""
    if "up" not in config and "front" not in config:
        return np.eye(3)
    up = np.asarray(_vector(config.get("up", HABITAT_UP), 3, "up", source))
    front = np.asarray(_vector(config.get("front", HABITAT_FRONT), 3, "front", source))
    if np.linalg.norm(up) < 1e-9 or np.linalg.norm(front) < 1e-9 or abs(np.dot(up, front)) > 1e-3 * np.linalg.norm(up) * np.linalg.norm(front):
        raise SceneError(source, "up", "up and front must be non-zero and orthogonal")
    up, front = up / np.linalg.norm(up), front / np.linalg.norm(front)
    source_basis = np.stack([np.cross(front, up), up, -front], axis=1)  # columns: the asset's right, up, back
    return source_basis.T  # its inverse: asset -> habitat (x right, y up, z back)


def _origin(value: Any, where: str, source: str, default: str) -> str:
    if value is None:
        return default
    if not isinstance(value, str) or value.strip().lower() not in ORIGINS:
        raise SceneError(source, where, f"{value!r}; expected \"asset_local\" or \"COM\"")
    return ORIGINS[value.strip().lower()]


def _vector(value: Any, count: int, where: str, source: str) -> list[float]:
    if not isinstance(value, list) or len(value) != count or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
    ):
        raise SceneError(source, where, f"expected {count} finite numbers")
    return [float(v) for v in value]


def _quaternion(value: Any, where: str, source: str) -> tuple[float, float, float, float]:
    w, x, y, z = _vector(value, 4, where, source)
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    if norm < 1e-9:
        raise SceneError(source, where, "a zero quaternion (habitat's order: [w, x, y, z])")
    return (w / norm, x / norm, y / norm, z / norm)
