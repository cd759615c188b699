"""Parts -> trimesh meshes for the console's 3D view: the same solids the simulator renders.

Colours are per vertex (each primitive has its own vertices, so no colour bleeds between
parts); a mesh home's triangles are coloured per face, as the camera draws them. Procedural textures are not drawn here: textured parts show their base colour.
"""

from __future__ import annotations

from collections import defaultdict
from typing import TYPE_CHECKING, Iterable, cast

import numpy as np

from .parts import Part, scene_parts
from .schema import Scene

if TYPE_CHECKING:  # trimesh is imported where a mesh is made: the simulator does without it
    import trimesh

CYLINDER_SECTIONS = 20
SPHERE_SUBDIVISIONS = 2


def part_mesh(part: Part, cut_above: float | None = None):
    """One part as a coloured trimesh in world coordinates (a mesh part: its own triangles,
    without those lying wholly above `cut_above`)."""
    import trimesh

    if part.shape == "mesh":
        return mesh_part_mesh(part, cut_above)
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


def mesh_part_mesh(part: Part, cut_above: float | None = None):
    """A mesh home's owner as a face-coloured trimesh: each triangle in its colour as drawn (its
    texel at the centroid times its tint), the ceiling cut away above `cut_above`."""
    import trimesh

    from .mesh_home.home import face_colours

    soup = part.mesh.soup
    keep = np.ones(soup.triangles, bool) if cut_above is None else soup.positions[..., 2].min(axis=1) <= cut_above
    soup = soup.subset(np.nonzero(keep)[0])
    vertices = soup.positions.reshape(-1, 3).astype(np.float64)
    mesh = trimesh.Trimesh(vertices, np.arange(len(vertices)).reshape(-1, 3), process=False)
    rgb = np.clip(np.rint(face_colours(soup) * 255), 0, 255).astype(np.uint8)
    visual = cast(trimesh.visual.ColorVisuals, mesh.visual)  # a mesh made without a texture has colours
    visual.face_colors = np.column_stack([rgb, np.full(len(rgb), 255, np.uint8)])
    return mesh


def owner_meshes(parts: Iterable[Part], cut_above: float | None = None) -> dict[str, trimesh.Trimesh]:
    """One mesh per owner ("sofa_1", "wall:3", "floor:kitchen"), in the order owners appear."""
    import trimesh

    grouped: dict[str, list] = defaultdict(list)
    for part in parts:
        grouped[part.owner].append(part_mesh(part, cut_above))
    # concatenate is typed for any geometry: of Trimeshes it makes a Trimesh
    return {owner: cast(trimesh.Trimesh, trimesh.util.concatenate(meshes)) for owner, meshes in grouped.items()}


def scene_meshes(scene: Scene) -> dict[str, trimesh.Trimesh]:
    return owner_meshes(scene_parts(scene))


def scene_mesh(scene: Scene, cut_ceiling: bool = False):
    """The whole scene as one coloured trimesh; `cut_ceiling`: without a mesh home's ceiling
    (the console's view from above; JSON apartments have none)."""
    import trimesh

    cut = scene.mesh.ceiling_cut_m if cut_ceiling and scene.mesh is not None else None
    return trimesh.util.concatenate([part_mesh(part, cut) for part in scene_parts(scene)])


def scene_mesh_glb(scene: Scene) -> bytes:
    """The scene as binary glTF, one node per owner (named after it)."""
    import trimesh

    gltf_scene = trimesh.Scene()
    for owner, mesh in scene_meshes(scene).items():
        gltf_scene.add_geometry(mesh, node_name=owner, geom_name=owner)
    return gltf_scene.export(file_type="glb")
