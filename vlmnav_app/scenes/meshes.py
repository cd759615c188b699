"""Parts -> trimesh meshes for the console's 3D view: the same solids the simulator renders.

Colours are per vertex (each primitive has its own vertices, so no colour bleeds between
parts). Procedural textures are not drawn here: textured parts show their base colour.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Iterable

import numpy as np

from .parts import Part, scene_parts
from .schema import Scene

CYLINDER_SECTIONS = 20
SPHERE_SUBDIVISIONS = 2


def part_mesh(part: Part):
    """One part as a coloured trimesh in world coordinates."""
    import trimesh

    if part.shape == "box":
        mesh = trimesh.creation.box(extents=part.size)
    elif part.shape == "cylinder":
        mesh = trimesh.creation.cylinder(radius=part.size[0] / 2, height=part.size[2], sections=CYLINDER_SECTIONS)
    elif part.shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=SPHERE_SUBDIVISIONS, radius=part.size[0] / 2)
    else:
        raise ValueError(f"unknown part shape {part.shape!r}")
    transform = trimesh.transformations.rotation_matrix(part.yaw, (0.0, 0.0, 1.0))
    transform[:3, 3] = part.position
    mesh.apply_transform(transform)
    rgba = np.array([*(round(c * 255) for c in part.color), 255], dtype=np.uint8)
    mesh.visual.vertex_colors = np.tile(rgba, (len(mesh.vertices), 1))
    return mesh


def owner_meshes(parts: Iterable[Part]) -> dict[str, object]:
    """One mesh per owner ("sofa_1", "wall:3", "floor:kitchen"), in the order owners appear."""
    import trimesh

    grouped: dict[str, list] = defaultdict(list)
    for part in parts:
        grouped[part.owner].append(part_mesh(part))
    return {owner: trimesh.util.concatenate(meshes) for owner, meshes in grouped.items()}


def scene_meshes(scene: Scene) -> dict[str, object]:
    return owner_meshes(scene_parts(scene))


def scene_mesh(scene: Scene):
    """The whole scene as one coloured trimesh."""
    import trimesh

    return trimesh.util.concatenate([part_mesh(part) for part in scene_parts(scene)])


def scene_mesh_glb(scene: Scene) -> bytes:
    """The scene as binary glTF, one node per owner (named after it)."""
    import trimesh

    gltf_scene = trimesh.Scene()
    for owner, mesh in scene_meshes(scene).items():
        gltf_scene.add_geometry(mesh, node_name=owner, geom_name=owner)
    return gltf_scene.export(file_type="glb")
