"""A mesh home's triangles as an index buffer over welded vertices (render_gl.py draws them).

A scan's corner is shared by about six triangles; the flat list of `gl_meshes.scene_mesh` gives
each triangle its own three 56-byte corners, and llvmpipe's vertex stage (one thread) shades
every one. Here the corners that carry the same bits in everything the vertex stage reads
(position, uv, colour, body, texture layer, tie rank) become one vertex, and each triangle's
normal, the one attribute that differs between the triangles around a corner (flat shading),
is read per triangle in the fragment shader from a texture indexed by gl_PrimitiveID. Every
triangle is drawn from the same numbers as the flat list: the same pixels.

The weld is exact: a 64-bit hash of each corner's 11 words groups the corners, and each corner
is then compared word for word with its group's first; a collision (never seen) falls back to
sorting the words themselves.

A loaded mesh home's indexed mesh is kept in the disk cache (`scenes/cache_folder.py`), named
by its parts' keys and the code, so a second load reads it instead of welding again.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import hashlib
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from vlmnav_app.scenes.cache_folder import read_entry, write_entry
from vlmnav_app.scenes.parts import Part

from .gl_meshes import _cross, _unit_rows

FACE_TEXTURE_WIDTH = 4096  # the per-triangle normals' texture: this many triangles a row
_PRIME = np.uint64(0x100000001B3)


@dataclass(frozen=True)
class FaceArrays:
    """The mesh parts' triangles, one row a triangle: what `gl_meshes.scene_mesh` puts in its
    flat list, before the corners are written out."""

    positions: np.ndarray  # (T, 3, 3) float32
    uvs: np.ndarray  # (T, 3, 2) float32
    colours: np.ndarray  # (T, 3, 3) float32
    ids: np.ndarray  # (T, 3) int32: body id, texture layer, tie rank
    normals: np.ndarray  # (T, 3) float32


@dataclass(frozen=True)
class IndexedMesh:
    floats: np.ndarray  # (U, 8) float32: position, uv, colour of each welded vertex
    ints: np.ndarray  # (U, 3) int32: body id, texture layer, tie rank
    indices: np.ndarray  # (3T,) uint32, triangles in the order of `face_normals`
    face_normals: np.ndarray  # (T, 3) float32, each triangle's normal

    @property
    def triangles(self) -> int:
        return len(self.indices) // 3


def face_arrays(parts: Sequence[Part], body_of_owner: dict[str, int], tie_rank: Callable[[int, int], int],
                image_layer: Callable[[np.ndarray], int]) -> FaceArrays:
    """The mesh parts' triangles with the numbers `scene_mesh` gives them (the same casts of the
    same values: corners, uvs, colours as the soup holds them, the normal of `mesh_triangles`)."""
    links: dict[str, int] = {}
    blocks = []
    for part in parts:
        link = links[part.owner] = links.get(part.owner, -1) + 1
        soup = part.mesh.soup
        body = body_of_owner[part.owner]
        table = np.array([image_layer(image) for image in soup.textures] + [-1], np.int32)
        ids = np.empty((soup.triangles, 3), np.int32)
        ids[:, 0], ids[:, 1], ids[:, 2] = body, table[soup.texture], tie_rank(body, link)
        blocks.append((soup, ids))
    positions = np.concatenate([soup.positions for soup, _ in blocks]).astype(np.float32, copy=False)
    corners = positions.astype(np.float64)
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    normals = _unit_rows(_cross(b - a, c - a)).astype(np.float32)
    return FaceArrays(positions,
                      np.concatenate([soup.uvs for soup, _ in blocks]).astype(np.float32, copy=False),
                      np.concatenate([soup.colours for soup, _ in blocks]).astype(np.float32, copy=False),
                      np.concatenate([ids for _, ids in blocks]), normals)


def weld(faces: FaceArrays, order: np.ndarray | None = None) -> IndexedMesh:
    """The triangles (in `order`, default as they are) over welded vertices, numbered by first
    use along the index buffer (what llvmpipe's vertex cache sees)."""
    if order is not None:
        faces = FaceArrays(*(getattr(faces, name)[order] for name in FaceArrays.__dataclass_fields__))
    count = len(faces.positions) * 3
    ids = np.repeat(faces.ids, 3, axis=0)
    words = [faces.positions.reshape(count, 3)[:, k] for k in range(3)]
    words += [faces.uvs.reshape(count, 2)[:, k] for k in range(2)]
    words += [faces.colours.reshape(count, 3)[:, k] for k in range(3)]
    words = [np.ascontiguousarray(w).view(np.uint32) for w in words] + [ids[:, k].view(np.uint32) for k in range(3)]
    vertex, first = _groups(words)  # vertex: each corner's group; first: its first corner
    floats = np.empty((len(first), 8), np.float32)
    floats[:, 0:3] = faces.positions.reshape(count, 3)[first]
    floats[:, 3:5] = faces.uvs.reshape(count, 2)[first]
    floats[:, 5:8] = faces.colours.reshape(count, 3)[first]
    return IndexedMesh(floats, np.ascontiguousarray(ids[first]), vertex.astype(np.uint32), faces.normals)


def _groups(words: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """(group, first) of rows that are equal in every word: each row's group, groups numbered
    by their first row, and each group's first row. A 64-bit hash of the words is sorted, then
    every row is compared word for word with its neighbour in that order (a hash collision, never
    seen, is sorted out by sorting the words themselves)."""
    key: np.ndarray = np.zeros(len(words[0]), np.uint64)  # the hash, then (collision) unique ranks
    for word in words:
        key ^= word
        key *= _PRIME
    key ^= key >> np.uint64(29)
    perm = np.argsort(key)
    ordered = key[perm]
    new = np.empty(len(perm), bool)
    new[:1] = True
    np.not_equal(ordered[1:], ordered[:-1], out=new[1:])
    if not all(_runs_equal(w[perm], new) for w in words):
        rows = np.ascontiguousarray(np.stack(words, axis=1))
        key = np.unique(rows.view(np.dtype((np.void, rows.shape[1] * 4))).ravel(), return_inverse=True)[1].ravel()
        perm = np.argsort(key, kind="stable")
        new[1:] = key[perm][1:] != key[perm][:-1]
    starts = np.flatnonzero(new)
    first = np.minimum.reduceat(perm, starts)  # each group's first row
    rank = np.argsort(first)
    number = np.empty(len(rank), np.int64)
    number[rank] = np.arange(len(rank))
    group = np.empty(len(perm), np.int64)
    group[perm] = number[np.cumsum(new) - 1]
    return group, first[rank]


def _runs_equal(ordered: np.ndarray, new: np.ndarray) -> bool:
    """Every row equal to the one before it, except where a new group starts."""
    return bool(((ordered[1:] == ordered[:-1]) | new[1:]).all())


def face_texture(normals: np.ndarray) -> tuple[tuple[int, int], np.ndarray]:
    """(width, height) and the (height, width, 3) float32 texels of the per-triangle normals."""
    rows = max(1, -(-len(normals) // FACE_TEXTURE_WIDTH))
    data = np.zeros((rows * FACE_TEXTURE_WIDTH, 3), np.float32)
    data[: len(normals)] = normals
    return (FACE_TEXTURE_WIDTH, rows), data


# ---------------------------------------------------------------------------- disk cache
CACHE_KIND = "gl_meshes"  # beside the mesh homes and rasters (scenes/cache_folder.py)
CACHE_VERSION = 1
_CODE = ("gl_indexed.py", "gl_meshes.py", "render_gl.py")
_FLAT_CODE = (*_CODE, "textures.py")  # a box-built scene's list: its boxes are textures.py's faces too


def entry_name(parts: Sequence[Part], body_of_owner: dict[str, int], tie_rank: Callable[[int, int], int],
               image_layer: Callable[[np.ndarray], int], settings: tuple) -> str | None:
    """The disk-cache entry of a mesh home's indexed mesh: each part's key (home digest + owner),
    size, body, tie rank and texture layers, the chunking `settings`, and the code that reads the
    home and builds the mesh; None where a part has no key (not a loaded mesh home)."""
    from vlmnav_app.scenes.mesh_home.load import _code_digest

    described = []
    for part, body, rank in _ranked(parts, body_of_owner, tie_rank):
        key = getattr(part.mesh, "key", None)
        if not isinstance(key, str) or not key:
            return None
        described.append((key, part.mesh.soup.triangles, body, rank,
                          tuple(image_layer(image) for image in part.mesh.soup.textures)))
    return _entry_digest((CACHE_VERSION, settings, described, _code_digest()), _CODE)


def flat_entry_name(parts: Sequence[Part], body_of_owner: dict[str, int], tie_rank: Callable[[int, int], int],
                    layer_of: Callable[[Part], int]) -> str:
    """The disk-cache entry of a box-built scene's welded flat list (`render_gl.welded_corners`
    of `gl_meshes.scene_mesh`): every part as it is (shape, size, pose, colour, texture), its
    body, tie rank and texture layer, and the code that builds the list."""
    described = [(repr(part), body, rank, layer_of(part)) for part, body, rank in _ranked(parts, body_of_owner, tie_rank)]
    return "flat-" + _entry_digest((CACHE_VERSION, "flat", described), _FLAT_CODE)


def _ranked(parts: Sequence[Part], body_of_owner: dict[str, int], tie_rank: Callable[[int, int], int]):
    """Each part with its body and tie rank (its link: its place among its owner's parts)."""
    links: dict[str, int] = {}
    for part in parts:
        link = links[part.owner] = links.get(part.owner, -1) + 1
        body = body_of_owner[part.owner]
        yield part, body, tie_rank(body, link)


def _entry_digest(described: tuple, code: tuple[str, ...]) -> str:
    digest = hashlib.sha256(repr(described).encode())
    digest.update(_code_bytes(code))
    return digest.hexdigest()[:24]


@lru_cache(maxsize=None)
def _code_bytes(names: tuple[str, ...]) -> bytes:
    """The source of these modules of sim/, read once a process (an entry's name hashes it)."""
    here = Path(__file__).resolve().parent
    return b"".join((here / name).read_bytes() for name in names)


def save_entry(name: str, mesh: IndexedMesh, chunks: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
    first, count, corners = chunks
    write_entry(CACHE_KIND, name, {"floats": mesh.floats, "ints": mesh.ints, "indices": mesh.indices,
                                   "face_normals": mesh.face_normals, "chunk_first": first,
                                   "chunk_count": count, "chunk_corners": corners})


def read_entry_mesh(name: str):
    """(IndexedMesh, (first, count, corners)) as saved, or None (absent, damaged, inconsistent)."""
    data = read_entry(CACHE_KIND, name)
    if data is None:
        return None
    try:
        mesh = IndexedMesh(data["floats"].astype(np.float32, copy=False), data["ints"].astype(np.int32, copy=False),
                           data["indices"].astype(np.uint32, copy=False),
                           data["face_normals"].astype(np.float32, copy=False))
        chunks = (data["chunk_first"].astype(np.int64), data["chunk_count"].astype(np.int64),
                  data["chunk_corners"].astype(float))
    except KeyError:
        return None
    first, count, corners = chunks
    consistent = (mesh.floats.ndim == 2 and mesh.floats.shape[1] == 8 and mesh.ints.shape == (len(mesh.floats), 3)
                  and mesh.face_normals.shape == (len(mesh.indices) // 3, 3) and len(mesh.indices) % 3 == 0
                  and (len(mesh.indices) == 0 or int(mesh.indices.max()) < len(mesh.floats))
                  and first.shape == count.shape and corners.shape == (len(first), 8, 4)
                  and int(count.sum()) == len(mesh.indices))
    return (mesh, chunks) if consistent else None


def save_flat_entry(name: str, floats: np.ndarray, ints: np.ndarray, indices: np.ndarray) -> None:
    write_entry(CACHE_KIND, name, {"floats": floats, "ints": ints, "indices": indices})


def read_flat_entry(name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(floats, ints, indices) as saved, or None (absent, damaged, inconsistent)."""
    data = read_entry(CACHE_KIND, name)
    if data is None:
        return None
    try:
        floats, ints, indices = data["floats"], data["ints"], data["indices"]
    except KeyError:
        return None
    consistent = (floats.dtype == np.float32 and ints.dtype == np.int32 and indices.dtype == np.uint32
                  and floats.ndim == 2 and floats.shape[1] == 11 and ints.shape == (len(floats), 3)
                  and indices.ndim == 1 and len(indices) % 3 == 0
                  and (len(indices) == 0 or int(indices.max()) < len(floats)))
    return (floats, ints, indices) if consistent else None
