"""HM3D-Semantics v0.2: `NAME.semantic.txt` and `NAME.semantic.glb` -> an object id per triangle.

`NAME.semantic.txt`: a header line, then one line per object, `id,HEXCOLOUR,"raw category",region`
(HEXCOLOUR six hex digits, with or without '#'; region an integer, -1 or empty: none).
`NAME.semantic.glb`: the same surfaces as `NAME.glb`, each object's triangles painted in its
colour, by vertex colour or by texture. A triangle's colour is its corners' common colour (the
majority where they differ) or the texel at its centroid's uv; the colour names the object.

The semantic mesh need not be triangulated like the render mesh (HM3D's is not): each render
triangle takes the id of the semantic triangle whose centroid is nearest its own (exactly the
same triangle when both meshes are the same, as in an export).
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ...errors import SceneError
from .soup import MeshSoup, sample_texture

UNKNOWN_COLOUR_SHARE = 0.2  # more of the semantic surface in colours the table lacks: they disagree
BOUNDS_TOLERANCE = 0.05  # of the render mesh's diagonal
_HEX = re.compile(r"#?([0-9a-fA-F]{6})")


@dataclass(frozen=True)
class SemanticObject:
    id: int
    colour: tuple[int, int, int]
    raw_category: str
    region: int | None


def read_table(path: Path, max_objects: int) -> dict[int, SemanticObject]:
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8", errors="strict")
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(source, "file", f"cannot be read ({error})") from None
    rows = list(csv.reader(io.StringIO(text)))
    objects: dict[int, SemanticObject] = {}
    for number, row in enumerate(rows[1:], start=2):
        if not row or not "".join(row).strip():
            continue
        if len(row) < 3:
            raise SceneError(source, f"line {number}", "expected id,HEXCOLOUR,\"category\",region")
        try:
            object_id = int(row[0])
        except ValueError:
            raise SceneError(source, f"line {number}", f"id {row[0][:40]!r} is not an integer") from None
        match = _HEX.fullmatch(row[1].strip())
        if not match:
            raise SceneError(source, f"line {number}", f"colour {row[1][:40]!r} is not six hex digits")
        value = int(match.group(1), 16)
        region = _region(row[3] if len(row) > 3 else "", source, number)
        if object_id in objects:
            raise SceneError(source, f"line {number}", f"id {object_id} appears twice")
        objects[object_id] = SemanticObject(object_id, (value >> 16, (value >> 8) & 255, value & 255),
                                            " ".join(row[2].split())[:80], region)
        if len(objects) > max_objects:
            raise SceneError(source, "objects", f"more than {max_objects}")
    if not objects:
        raise SceneError(source, "objects", "none listed (a header line, then id,HEXCOLOUR,\"category\",region)")
    colours = [o.colour for o in objects.values()]
    if len(set(colours)) != len(colours):
        raise SceneError(source, "colours", "two objects share a colour: the mesh could not tell them apart")
    return objects


def _region(text: str, source: str, number: int) -> int | None:
    text = text.strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        raise SceneError(source, f"line {number}", f"region {text[:40]!r} is not an integer") from None
    return None if value < 0 else value


def face_colours(soup: MeshSoup) -> np.ndarray:
    """(F, 3) uint8: each semantic triangle's colour (see the module docstring)."""
    corners = np.rint(soup.colours * 255).astype(np.int64)
    packed = (corners[..., 0] << 16) | (corners[..., 1] << 8) | corners[..., 2]
    colour = np.where(packed[:, 1] == packed[:, 2], packed[:, 1], packed[:, 0])
    for layer, image in enumerate(soup.textures):
        faces = np.nonzero(soup.texture == layer)[0]
        if len(faces):
            texel = sample_texture(image, soup.uvs[faces].mean(axis=1)).astype(np.int64)
            colour[faces] = (texel[:, 0] << 16) | (texel[:, 1] << 8) | texel[:, 2]
    return np.stack([(colour >> 16) & 255, (colour >> 8) & 255, colour & 255], axis=1).astype(np.uint8)


def semantic_ids(semantic: MeshSoup, objects: dict[int, SemanticObject], source: str) -> np.ndarray:
    """(F,) object id of each semantic triangle, 0 where its colour is in no line of the table."""
    colours = face_colours(semantic).astype(np.int64)
    packed = (colours[:, 0] << 16) | (colours[:, 1] << 8) | colours[:, 2]
    keys = np.array([(c[0] << 16) | (c[1] << 8) | c[2] for c in (o.colour for o in objects.values())], np.int64)
    ids = np.array(list(objects), np.int64)
    order = np.argsort(keys)
    position = np.searchsorted(keys[order], packed).clip(0, len(keys) - 1)
    found = keys[order][position] == packed
    result = np.where(found, ids[order][position], 0)
    _, areas = _areas(semantic.positions)
    unknown = float(areas[~found].sum()) / max(float(areas.sum()), 1e-12)
    if unknown > UNKNOWN_COLOUR_SHARE:
        raise SceneError(source, "colours", f"{unknown:.0%} of the semantic mesh is painted in colours its "
                         "semantic.txt does not list: the two disagree")
    return result


def transfer_ids(render: MeshSoup, semantic: MeshSoup, ids: np.ndarray, source: str) -> np.ndarray:
    """(F_render,) object id of each render triangle, from the nearest semantic triangle."""
    lo_r, hi_r = render.positions.reshape(-1, 3).min(0), render.positions.reshape(-1, 3).max(0)
    lo_s, hi_s = semantic.positions.reshape(-1, 3).min(0), semantic.positions.reshape(-1, 3).max(0)
    diagonal = float(np.linalg.norm(hi_r - lo_r))
    off = float(max(np.abs(lo_r - lo_s).max(), np.abs(hi_r - hi_s).max()))
    if off > BOUNDS_TOLERANCE * max(diagonal, 1e-6):
        raise SceneError(source, "semantic mesh", f"its bounds are {off:.2f} m off the render mesh's: the two "
                         "do not describe the same surfaces (or not in the same frame)")
    render_c, semantic_c = render.positions.mean(axis=1), semantic.positions.mean(axis=1)
    if len(render_c) == len(semantic_c) and np.allclose(render_c, semantic_c, atol=1e-5):
        return ids.copy()
    _, nearest = cKDTree(semantic_c).query(render_c, k=1)
    return ids[nearest]


def _areas(positions: np.ndarray):
    a, b, c = positions[:, 0].astype(float), positions[:, 1].astype(float), positions[:, 2].astype(float)
    cross = np.cross(b - a, c - a)
    return cross, np.linalg.norm(cross, axis=1) / 2.0
