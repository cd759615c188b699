"""Scene parts -> one flat triangle list for the OpenGL renderer (render_gl.py).

The triangles are the ones TinyRenderer draws for the same parts, so both renderers show the
same silhouettes and shading:

- box: 6 flat faces with their face normals; a textured box carries the same metric UVs as
  the raw-vertex mesh that textures.py gives pybullet (`box_mesh`).
- cylinder: pybullet's visual cylinder is the convex hull of two rings of 32 points at
  (r sin(2 pi i / 32), r cos(2 pi i / 32)), each vertex's normal its position from the centre
  (normalised), shared by side and caps; reproduced here.
- sphere: pybullet draws the convex hull of its 42 unit-sphere sample directions
  (btShapeHull): an icosahedron with poles on z, the upper ring at azimuths 0, 72, ... deg and
  the lower at 36, 108, ..., with every edge's midpoint pushed out to the sphere. Rebuilt
  here the same way (scipy's hull of the same points gives the same triangles). Normal =
  position.

- mesh (a mesh home's owner): its own triangles, flat-shaded, with their corner colours and
  base-colour textures.

Everything is pre-transformed to world coordinates once (the scene is static), so one draw
call with one matrix draws the whole scene. Each vertex carries the pybullet body id of its
owner (the instance mask value) and a texture layer (-1: untextured).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable, Sequence

import numpy as np

from vlmnav_app.scenes.parts import Part

from .textures import BOX_FACES

CYLINDER_POINTS = 32  # pybullet's numSteps for visual cylinders (TinyRendererVisualShapeConverter)
# float32 per vertex: position 3, normal 3, uv 2, base colour 3; int32: body id, texture layer
VERTEX_FLOATS = 11


@dataclass(frozen=True)
class SceneMesh:
    floats: np.ndarray  # (V, 11) float32: position, normal, uv, colour (0..1)
    ints: np.ndarray  # (V, 3) int32: body id, texture layer (-1: none), tie rank

    @property
    def triangles(self) -> int:
        return len(self.floats) // 3


@lru_cache(maxsize=1)
def _unit_box():
    """The unit box of `textures.box_mesh` as arrays: per vertex its corner direction, its
    face's u and v axes and normal; and the indices. A scene has thousands of boxes: building
    each from these (numpy, no Python loop) gives the same numbers as box_mesh, faster."""
    corners, us, vs, normals, indices = [], [], [], [], []
    for normal, u_axis, v_axis in BOX_FACES:
        n, u, v = (np.asarray(a, float) for a in (normal, u_axis, v_axis))
        base = len(corners)
        for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            corners.append(n + su * u + sv * v)  # the same operations, in the same order
            us.append(u)
            vs.append(v)
            normals.append(n)
        indices += [base, base + 1, base + 2, base, base + 2, base + 3]
    return tuple(_frozen(np.asarray(a)) for a in (corners, us, vs, normals, indices))


def _frozen(array: np.ndarray) -> np.ndarray:
    """A cached array is shared by every part: nobody may write into it."""
    array.flags.writeable = False
    return array


def _box(part: Part, scale: float):
    corners, us, vs, normals, indices = _unit_box()
    vertices = corners * (np.asarray(part.size, float) / 2)
    uvs = np.stack([(vertices * us).sum(axis=1), (vertices * vs).sum(axis=1)], axis=1) / scale
    return vertices, indices, uvs, normals


@lru_cache(maxsize=1)
def _cylinder_indices() -> np.ndarray:
    n = CYLINDER_POINTS
    indices = []
    for i in range(n):
        j = (i + 1) % n
        indices += [i, j, n + j, i, n + j, n + i]  # side quad
    for i in range(1, n - 1):
        indices += [0, i, i + 1, n, n + i + 1, n + i]  # caps as fans
    return _frozen(np.asarray(indices, int))


def _cylinder(part: Part):
    radius, half = part.size[0] / 2, part.size[2] / 2
    angles = 2 * math.pi * np.arange(CYLINDER_POINTS) / CYLINDER_POINTS
    ring = np.stack([radius * np.sin(angles), radius * np.cos(angles)], axis=1)
    top = np.column_stack([ring, np.full(CYLINDER_POINTS, half)])
    bottom = np.column_stack([ring, np.full(CYLINDER_POINTS, -half)])
    vertices = np.vstack([top, bottom])
    n = CYLINDER_POINTS
    return vertices, _cylinder_indices(), np.full((2 * n, 2), 0.5), _unit_rows(vertices)


@lru_cache(maxsize=1)
def _unit_sphere_points() -> np.ndarray:
    """The 42 directions of pybullet's sphere hull (see the module docstring)."""
    ring_z = 1 / math.sqrt(5)
    ring_r = 2 / math.sqrt(5)
    corners = [(0.0, 0.0, 1.0), (0.0, 0.0, -1.0)]
    for k in range(5):
        for offset, z in ((0.0, ring_z), (36.0, -ring_z)):
            azimuth = math.radians(offset + 72.0 * k)
            corners.append((ring_r * math.cos(azimuth), ring_r * math.sin(azimuth), z))
    points = np.asarray(corners)
    edge = np.min([np.linalg.norm(a - b) for i, a in enumerate(points) for b in points[i + 1 :]])
    midpoints = [
        (a + b) / 2
        for i, a in enumerate(points)
        for b in points[i + 1 :]
        if np.linalg.norm(a - b) < edge * 1.01
    ]
    return _frozen(np.vstack([points, _unit_rows(np.asarray(midpoints))]))


@lru_cache(maxsize=256)
def _sphere_faces(radius: float) -> np.ndarray:
    """The hull's triangles at this radius, once per radius (a scene's spheres share a few
    sizes). Qhull lists the same faces in another order for another scale, so the order is
    kept exactly as it was by computing the hull of the scaled points, not of the unit ones."""
    from scipy.spatial import ConvexHull

    return _frozen(ConvexHull(_unit_sphere_points() * radius).simplices.ravel())


def _sphere(part: Part):
    directions = _unit_sphere_points()
    vertices = directions * (part.size[0] / 2)
    return vertices, _sphere_faces(part.size[0] / 2), np.full((len(vertices), 2), 0.5), directions


def _unit_rows(vectors: np.ndarray) -> np.ndarray:
    lengths = np.linalg.norm(vectors, axis=1, keepdims=True)
    return vectors / np.maximum(lengths, 1e-12)


def _cross(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Row-wise u x v: the products and differences np.cross computes, without its set-up
    (which cost more than the arithmetic for a part's dozen triangles)."""
    out = np.empty_like(u)
    out[:, 0] = u[:, 1] * v[:, 2] - u[:, 2] * v[:, 1]
    out[:, 1] = u[:, 2] * v[:, 0] - u[:, 0] * v[:, 2]
    out[:, 2] = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    return out


def _outward(vertices: np.ndarray, indices: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Triangles wound counter-clockwise seen from outside (against their vertex normals), so
    back faces can be culled whatever order a generator used."""
    tri = indices.reshape(-1, 3).copy()
    a, b, c = (vertices[tri[:, k]] for k in range(3))
    facing = np.einsum("ij,ij->i", _cross(b - a, c - a), normals[tri].sum(axis=1))
    flip = facing < 0
    tri[flip] = tri[flip][:, [0, 2, 1]]
    return tri.ravel()


def _to_world(part: Part, points: np.ndarray, is_direction: bool = False) -> np.ndarray:
    c, s = math.cos(part.yaw), math.sin(part.yaw)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out = points @ rotation.T
    return out if is_direction else out + np.asarray(part.position, float)


def mesh_triangles(part: Part):
    """A mesh part's own triangles (already in world coordinates), flat-shaded by face normal."""
    soup = part.mesh.soup
    positions = soup.positions.astype(np.float64)
    a, b, c = positions[:, 0], positions[:, 1], positions[:, 2]
    normals = _unit_rows(_cross(b - a, c - a))
    return positions.reshape(-1, 3), np.repeat(normals, 3, axis=0), soup.uvs.reshape(-1, 2)


def part_triangles(part: Part):
    """(positions, normals, uvs) of one part's triangles in world coordinates, 3 rows each."""
    if part.shape == "mesh":
        return mesh_triangles(part)
    if part.shape == "box":
        scale = max(part.texture_scale, 1e-3)
        vertices, indices, uvs, normals = _box(part, scale)
    elif part.shape == "cylinder":
        vertices, indices, uvs, normals = _cylinder(part)
    elif part.shape == "sphere":
        vertices, indices, uvs, normals = _sphere(part)
    else:
        raise ValueError(f"unknown part shape {part.shape!r}")
    indices = _outward(vertices, indices, normals)
    positions = _to_world(part, vertices[indices])
    return positions, _to_world(part, normals[indices], is_direction=True), uvs[indices]


def scene_mesh(
    parts: Sequence[Part],
    body_of_owner: dict[str, int],
    texture_layer: Callable[[Part], int],
    tie_rank: Callable[[int, int], int],
    image_layer: Callable[[np.ndarray], int] = lambda image: -1,
) -> SceneMesh:
    """All parts as one triangle list. `texture_layer(part)` gives the part's layer in the
    renderer's texture array, or -1 to draw its flat colour; `tie_rank(body, link)` the
    depth steps that decide exact depth ties (render_gl.py), link being the part's index
    among its owner's parts (its pybullet link). A mesh part's triangles keep their own
    corner colours and base-colour textures (`image_layer(image)`: the image's layer)."""
    floats, ints = [], []
    links: dict[str, int] = {}
    for part in parts:
        link = links[part.owner] = links.get(part.owner, -1) + 1
        if part.shape == "mesh":
            block, layers = _mesh_block(part, image_layer)
            floats.append(block)
            body = body_of_owner[part.owner]
            ids = np.empty((len(block), 3), np.int32)
            ids[:, 0], ids[:, 1], ids[:, 2] = body, layers, tie_rank(body, link)
            ints.append(ids)
            continue
        layer = texture_layer(part)
        positions, normals, uvs = part_triangles(part)
        # a textured surface takes its colour from the texture (pybullet: white tint)
        colour = (1.0, 1.0, 1.0) if layer >= 0 else part.color
        block = np.empty((len(positions), VERTEX_FLOATS), np.float32)
        block[:, 0:3], block[:, 3:6], block[:, 6:8], block[:, 8:11] = positions, normals, uvs, colour
        floats.append(block)
        body = body_of_owner[part.owner]
        ints.append(np.tile(np.array([body, layer, tie_rank(body, link)], np.int32), (len(positions), 1)))
    if not floats:
        return SceneMesh(np.zeros((0, VERTEX_FLOATS), np.float32), np.zeros((0, 3), np.int32))
    return SceneMesh(np.vstack(floats), np.vstack(ints))


def _mesh_block(part: Part, image_layer: Callable[[np.ndarray], int]):
    """(V, 11) floats and (V,) texture layers of a mesh part: corner colours as they are (a
    texture's tint where textured), each triangle's texture mapped to its renderer layer."""
    soup = part.mesh.soup
    positions, normals, uvs = mesh_triangles(part)
    block = np.empty((len(positions), VERTEX_FLOATS), np.float32)
    block[:, 0:3], block[:, 3:6], block[:, 6:8] = positions, normals, uvs
    block[:, 8:11] = soup.colours.reshape(-1, 3)
    table = np.array([image_layer(image) for image in soup.textures] + [-1], np.int32)
    return block, np.repeat(table[soup.texture], 3)  # index -1 picks the trailing -1
