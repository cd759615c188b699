"""The bundled scenes, found by name (a file stem in scenes/) or given as a path.

Bundled scenes live in the repository's `scenes/` folder (editable install) or, in a wheel,
in `vlmnav_app/_bundled/scenes` (pyproject force-includes the folder there).
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from ..errors import UserError
from .mesh_home import is_mesh_reference, load_mesh_home
from .schema import Scene
from .loader import load_scene

_PACKAGE = Path(__file__).resolve().parents[1]
CANDIDATE_DIRS = (_PACKAGE / "_bundled" / "scenes", _PACKAGE.parent / "scenes")


def bundled_dir() -> Path:
    for folder in CANDIDATE_DIRS:
        if folder.is_dir() and any(folder.glob("*.json")):
            return folder
    raise UserError(f"no bundled scenes found (looked in {', '.join(str(p) for p in CANDIDATE_DIRS)})")


def is_scene_file(text: str) -> bool:
    """A scene reference that is a file path (a JSON apartment or a mesh home), not a name."""
    return str(text).endswith(".json") or is_mesh_reference(str(text))


def list_scenes() -> list[str]:
    """Names of the bundled scenes, sorted."""
    return sorted(path.stem for path in bundled_dir().glob("*.json"))


def scene_path(name_or_path: str | Path) -> Path:
    """A bundled scene's file by name, or the given path when it names a file."""
    text = str(name_or_path)
    path = Path(text)
    if is_scene_file(text) or path.is_file() or len(path.parts) > 1:
        if not path.is_file():
            raise UserError(f"scene file not found: {text}")
        return path
    candidate = bundled_dir() / f"{text}.json"
    if not candidate.is_file():
        raise UserError(f"unknown scene {text!r}; bundled scenes: {', '.join(list_scenes())} (or give a .json path)")
    return candidate


def load_named(name_or_path: str | Path) -> Scene:
    """Load (and validate) a bundled scene by name, a scene file by path, or a mesh home
    (`mesh_home`: a .glb/.gltf/.obj/.ply path, maybe with `#up=y|z`)."""
    if is_mesh_reference(str(name_or_path)):
        return load_mesh_home(name_or_path)
    path = scene_path(name_or_path)
    if path.parent == bundled_dir():
        return _load_bundled_cached(path.stem, path.stat().st_mtime_ns)
    return load_scene(path)


@lru_cache(maxsize=16)
def _load_bundled_cached(name: str, mtime_ns: int) -> Scene:
    """Bundled files are read-only in practice; cache them (Scene is immutable)."""
    return load_scene(bundled_dir() / f"{name}.json")


# Names other parts use for the same calls.
scene_names = bundled_names = list_scenes
load_bundled = load_named
