"""Checks of a glTF/GLB container before trimesh reads it: a malformed file or a texture that
is not there is a one-line SceneError here, not a traceback (or a silently untextured home)
from inside the reader."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

from ...errors import SceneError

GLB_MAGIC = b"glTF"
CHUNK_JSON = 0x4E4F534A


def gltf_document(path: Path) -> dict[str, Any] | None:
    """The glTF JSON of a .glb or .gltf file (None for other formats), checked for shape."""
    suffix = path.suffix.lower()
    if suffix == ".glb":
        return _glb_json(path)
    if suffix == ".gltf":
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise SceneError(str(path), "file", f"not glTF JSON ({error})") from None
        if not isinstance(document, dict):
            raise SceneError(str(path), "file", "not a glTF document (the top level is not an object)")
        return document
    return None


def _glb_json(path: Path) -> dict[str, Any]:
    data = path.read_bytes()
    if len(data) < 20 or data[:4] != GLB_MAGIC:
        raise SceneError(str(path), "file", "not a GLB file (no 'glTF' header)")
    version, length = struct.unpack_from("<II", data, 4)
    if version != 2:
        raise SceneError(str(path), "file", f"GLB version {version}; only glTF 2.0 is read")
    if length != len(data):
        raise SceneError(str(path), "file", f"truncated or padded GLB: the header says {length} bytes, the file has {len(data)}")
    chunk_length, chunk_type = struct.unpack_from("<II", data, 12)
    if chunk_type != CHUNK_JSON or 20 + chunk_length > len(data):
        raise SceneError(str(path), "file", "malformed GLB: the first chunk is not its JSON")
    try:
        document = json.loads(data[20 : 20 + chunk_length].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise SceneError(str(path), "file", f"malformed GLB JSON ({error})") from None
    if not isinstance(document, dict):
        raise SceneError(str(path), "file", "malformed GLB JSON (the top level is not an object)")
    return document


def check_images(path: Path, document: dict[str, Any]) -> None:
    """Every image a material uses must be in the file or beside it."""
    images = document.get("images") or []
    if not isinstance(images, list):
        raise SceneError(str(path), "images", "not a list")
    for index, image in enumerate(images):
        if not isinstance(image, dict):
            raise SceneError(str(path), f"images[{index}]", "not an object")
        uri = image.get("uri")
        if uri is None:
            if "bufferView" not in image:
                raise SceneError(str(path), f"images[{index}]", "neither a uri nor a bufferView")
            continue
        if not isinstance(uri, str):
            raise SceneError(str(path), f"images[{index}].uri", "not text")
        if uri.startswith("data:"):
            continue
        if "://" in uri or uri.startswith("/") or ".." in Path(uri).parts:
            raise SceneError(str(path), f"images[{index}].uri", f"{uri!r}: only files beside the mesh are read")
        if not (path.parent / uri).is_file():
            raise SceneError(str(path), f"images[{index}].uri", f"missing texture {uri!r} (looked beside the mesh)")


def triangle_count(document: dict[str, Any]) -> int:
    """Triangles the document's primitives declare (indices or positions / 3), without reading them."""
    accessors = document.get("accessors") or []
    total = 0
    for mesh in document.get("meshes") or []:
        for primitive in (mesh or {}).get("primitives") or []:
            if not isinstance(primitive, dict):
                continue
            index = primitive.get("indices")
            if index is None:
                index = (primitive.get("attributes") or {}).get("POSITION")
            if isinstance(index, int) and 0 <= index < len(accessors) and isinstance(accessors[index], dict):
                count = accessors[index].get("count", 0)
                total += int(count) // 3 if isinstance(count, int) else 0
    return total
