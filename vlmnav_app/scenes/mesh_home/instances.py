"""A habitat scene plan (`habitat_scene.ScenePlan`) -> one triangle soup in habitat's world frame,
with the triangles each object instance owns. Each distinct mesh is read once (`reader.read_soup`)
and placed per instance (`habitat_scene` says how); its textures are one set of layers however
often it is placed. A placement that mirrors (a negative scale) has its corners reordered so that
its triangles keep facing outwards (the floor and ceiling are found by their normals).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import SceneError
from .container import gltf_document, triangle_count
from .habitat_scene import Placement, ScenePlan
from .limits import MeshLimits
from .soup import MeshSoup, check_soup


def build_soup(plan: ScenePlan, limits: MeshLimits) -> tuple[MeshSoup, list[tuple[Placement, np.ndarray]]]:
    """(the soup, [(object placement, its face indices)]): the stage's triangles come first."""
    from .reader import read_soup  # trimesh: only when a home is read

    source = str(plan.source)
    placements = ([plan.stage] if plan.stage else []) + list(plan.objects)
    if not placements:
        raise SceneError(source, "object_instances", "no stage and no objects: nothing to load")
    _check_declared(placements, source, limits)
    meshes: dict[Path, MeshSoup] = {}
    layers: dict[Path, int] = {}
    textures: list[np.ndarray] = []
    parts, owned, start = [], [], 0
    for placement in placements:
        if placement.mesh not in meshes:
            meshes[placement.mesh] = read_soup(placement.mesh, limits)
            layers[placement.mesh] = len(textures)
            textures.extend(meshes[placement.mesh].textures)
            if len(textures) > limits.max_texture_layers:
                raise SceneError(source, "textures", f"more than {limits.max_texture_layers} textures in its meshes")
        mesh = meshes[placement.mesh]
        placed = place(mesh, placement)
        texture = np.where(placed.texture >= 0, placed.texture + layers[placement.mesh], -1).astype(np.int32)
        parts.append(MeshSoup(placed.positions, placed.colours, placed.uvs, texture, ()))
        if placement.index >= 0:
            owned.append((placement, np.arange(start, start + mesh.triangles)))
        start += mesh.triangles
        if start > limits.max_triangles:
            raise SceneError(source, "triangles", f"over {limits.max_triangles} in the stage and its object instances")
    soup = MeshSoup(np.concatenate([p.positions for p in parts]), np.concatenate([p.colours for p in parts]),
                    np.concatenate([p.uvs for p in parts]), np.concatenate([p.texture for p in parts]), tuple(textures))
    check_soup(soup, source, limits)
    return soup, owned


def place(mesh: MeshSoup, placement: Placement) -> MeshSoup:
    """The mesh's triangles where the placement puts them (habitat world frame)."""
    frame = np.asarray(placement.frame, float).reshape(3, 3)
    local = mesh.positions.reshape(-1, 3).astype(float) @ frame.T
    if placement.origin == "COM":
        centre = np.asarray(placement.com if placement.com is not None else (local.min(0) + local.max(0)) / 2)
        local = local - centre
    matrix = placement.matrix()
    world = local @ matrix.T + np.asarray(placement.translation)
    positions = world.reshape(mesh.positions.shape).astype(np.float32)
    if np.linalg.det(matrix @ frame) < 0:  # mirrored: keep the triangles facing out
        order = [0, 2, 1]
        return MeshSoup(positions[:, order], mesh.colours[:, order], mesh.uvs[:, order], mesh.texture, mesh.textures)
    return MeshSoup(positions, mesh.colours, mesh.uvs, mesh.texture, mesh.textures)


def _check_declared(placements, source: str, limits: MeshLimits) -> None:
    """The triangles the glTF meshes declare, times their placements, before any is read."""
    declared: dict[Path, int] = {}
    total = 0
    for placement in placements:
        if placement.mesh not in declared:
            document = gltf_document(placement.mesh)
            declared[placement.mesh] = triangle_count(document) if document is not None else 0
        total += declared[placement.mesh]
    if total > limits.max_triangles:
        raise SceneError(source, "triangles", f"{total} declared by the stage and the object instances' meshes "
                         f"together; at most {limits.max_triangles}")
