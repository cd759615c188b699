"""Reading habitat's dataset files from outside: bounded, gzip or plain JSON, one-line errors;
and finding an episode's `scene_id` under the user's scene folder.

A habitat split file (`val/val.json.gz`) often holds no episodes itself: they are in
`val/content/SCENE.json.gz` beside it, one file per scene, which habitat-lab reads in turn.
`read_documents` does the same (sorted, at most MAX_CONTENT_FILES).
"""

from __future__ import annotations

import gzip
import zlib
from pathlib import Path, PurePosixPath
from typing import Any

from .episode_io import EpisodeFileError, parse_json

MAX_FILE_BYTES = 200_000_000  # a file on disk; HM3D's and GOAT-Bench's are a few MB to tens of MB
MAX_JSON_BYTES = 400_000_000  # after gunzip: a gzip bomb stops here, not at the memory limit
MAX_CONTENT_FILES = 2000
_CHUNK = 1 << 20
DEFAULT_SCENE_PATH_PREFIX = "data/scene_datasets/"  # habitat-lab strips it before joining its scenes_dir
# Suffixes a habitat scene file ends in: HM3D ships NAME.basis.glb (Basis textures) and NAME.glb.
SCENE_SUFFIXES = (".basis.glb", ".glb")


def read_json_file(path: Path) -> Any:
    """One JSON document from a .json or .json.gz file, refused past the size limits."""
    source = str(path)
    if path.is_dir():
        raise EpisodeFileError(source, "", "is a directory, not an episode file")
    if not path.is_file():
        problem = "file not found" if not path.exists() else "not a regular file"
        raise EpisodeFileError(source, "", problem)
    if path.stat().st_size > MAX_FILE_BYTES:
        raise EpisodeFileError(source, "", f"larger than {MAX_FILE_BYTES // 1_000_000} MB (not an episode file)")
    raw = _read_bounded(path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise EpisodeFileError(source, "", "not a text file (expected UTF-8 JSON, or gzip of it)") from None
    return parse_json(source, text)


def _read_bounded(path: Path) -> bytes:
    source = str(path)
    with path.open("rb") as handle:
        zipped = handle.read(2) == b"\x1f\x8b"
    try:
        opener = gzip.open if zipped else open
        with opener(path, "rb") as handle:
            parts, total = [], 0
            while chunk := handle.read(_CHUNK):
                total += len(chunk)
                if total > MAX_JSON_BYTES:
                    raise EpisodeFileError(source, "", f"more than {MAX_JSON_BYTES // 1_000_000} MB of JSON "
                                           "(not an episode file)")
                parts.append(chunk)
    except (OSError, EOFError, zlib.error) as error:
        if isinstance(error, EpisodeFileError):
            raise
        what = "a damaged gzip file" if zipped else f"cannot read ({error.__class__.__name__})"
        raise EpisodeFileError(source, "", what) from None
    return b"".join(parts)


def read_documents(path: Path) -> list[tuple[Path, dict]]:
    """The file's document, or, for a split file without episodes, its content files'."""
    document = read_json_file(path)
    if not isinstance(document, dict):
        raise EpisodeFileError(str(path), "", "expected a JSON object at the top level")
    if document.get("episodes") or not (path.parent / "content").is_dir():
        return [(path, document)]
    files = sorted(p for p in (path.parent / "content").iterdir() if p.name.endswith((".json", ".json.gz")))
    if not files:
        raise EpisodeFileError(str(path), "episodes", "the list is empty (and content/ holds no episode files)")
    if len(files) > MAX_CONTENT_FILES:
        raise EpisodeFileError(str(path), "", f"content/ holds {len(files)} files; at most {MAX_CONTENT_FILES}")
    documents = []
    for file in files:
        content = read_json_file(file)
        if not isinstance(content, dict):
            raise EpisodeFileError(str(file), "", "expected a JSON object at the top level")
        documents.append((file, content))
    return documents


def scene_stem(scene_id: str) -> str:
    """`hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb` -> `TEEsavR23oF`."""
    name = PurePosixPath(scene_id.replace("\\", "/")).name
    for suffix in SCENE_SUFFIXES:
        if name.endswith(suffix):
            return name[: -len(suffix)]
    return name.rsplit(".", 1)[0] if "." in name else name


def scene_candidates(scene_id: str, scene_dir: Path) -> list[Path]:
    """Where `scene_id` may be under `scene_dir`, first hit wins. Habitat's prefix is dropped,
    then the id's leading folders one by one (DIR may be any folder above the scenes). In each
    folder the stem's plain `.glb` comes before the id's own file: HM3D's `.basis.glb` carries
    Basis Universal (KTX2) textures that are not decoded here, and HM3D's glb download puts
    `STEM.glb` beside the semantic files. Then DIR/STEM/STEM.glb (what `scenes export` writes),
    and last the stem's `.json` (one of our own apartments)."""
    text = scene_id.replace("\\", "/")
    if text.startswith(DEFAULT_SCENE_PATH_PREFIX):
        text = text[len(DEFAULT_SCENE_PATH_PREFIX):]
    relative = PurePosixPath(text)
    if relative.is_absolute() or ".." in relative.parts or not relative.parts:
        raise ValueError(f"scene_id must be a relative path without '..', got {scene_id!r}")
    stem = scene_stem(text)
    found: list[Path] = []
    for i in range(len(relative.parts)):
        folder = scene_dir / PurePosixPath(*relative.parts[i:-1])
        found += [folder / f"{stem}.glb", scene_dir / PurePosixPath(*relative.parts[i:])]
    found.append(scene_dir / stem / f"{stem}.glb")
    found += [scene_dir / PurePosixPath(*relative.parts[i:-1]) / f"{stem}.json" for i in range(len(relative.parts))]
    found.append(scene_dir / stem / f"{stem}.json")
    unique: list[Path] = []
    for path in found:
        if path not in unique:
            unique.append(path)
    return unique


def find_scene(scene_id: str, scene_dir: Path) -> Path | None:
    for path in scene_candidates(scene_id, scene_dir):
        if path.is_file():
            return path.resolve()
    return None
