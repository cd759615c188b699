"""Small mesh homes written for the tests with trimesh alone, following the published layouts
(HM3D-Semantics v0.2: NAME.glb, NAME.semantic.glb, NAME.semantic.txt; this project's
NAME.annotation.json), independently of the reader under test.

The home (simulator frame, metres): an 8 x 5 m flat, a living room (x 0..5) and a bedroom
(x 5..8) split by a wall with a door opening (y 2..3, lintel at 2.05 m), outer walls 2.5 m
high, a ceiling slab on top, a floor quad with a checker texture. Objects carry raw annotator
names that need the goal resolver's synonyms ("couch", "tv_monitor", "potted plant",
"dining chair", "wall shelf") and one that maps to nothing ("picture"). Files are Y-up as glTF says:
file (x, y, z) = (sim x, sim z, -sim y).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

WALL_H, T = 2.5, 0.1


@dataclass(frozen=True)
class Item:
    raw: str
    shape: str  # box | cylinder
    center: tuple[float, float, float]
    size: tuple[float, float, float]  # box extents; cylinder: (2r, 2r, h)
    rgb: tuple[int, int, int]
    region: int


def items() -> list[Item]:
    wall, ceiling = (225, 220, 210), (235, 235, 235)
    out = [
        Item("wall", "box", (4.0, -T / 2, WALL_H / 2), (8.0 + 2 * T, T, WALL_H), wall, -1),
        Item("wall", "box", (4.0, 5.0 + T / 2, WALL_H / 2), (8.0 + 2 * T, T, WALL_H), wall, -1),
        Item("wall", "box", (-T / 2, 2.5, WALL_H / 2), (T, 5.0, WALL_H), wall, -1),
        Item("wall", "box", (8.0 + T / 2, 2.5, WALL_H / 2), (T, 5.0, WALL_H), wall, -1),
        # the inner wall at x = 5 with its door opening at y 2..3 and the lintel above it
        Item("wall", "box", (5.0, 1.0, WALL_H / 2), (T, 2.0, WALL_H), wall, -1),
        Item("wall", "box", (5.0, 4.0, WALL_H / 2), (T, 2.0, WALL_H), wall, -1),
        Item("door frame", "box", (5.0, 2.5, (2.05 + WALL_H) / 2), (T, 1.0, WALL_H - 2.05), wall, -1),
        Item("ceiling", "box", (4.0, 2.5, WALL_H + 0.05), (8.0 + 2 * T, 5.0 + 2 * T, 0.1), ceiling, -1),
        Item("couch", "box", (2.0, 0.6, 0.425), (2.0, 0.9, 0.85), (180, 40, 40), 0),
        Item("tv_monitor", "box", (2.0, 4.75, 0.7), (1.0, 0.3, 1.4), (25, 25, 25), 0),
        Item("potted plant", "cylinder", (4.4, 4.4, 0.5), (0.5, 0.5, 1.0), (40, 140, 40), 0),
        Item("dining chair", "box", (0.8, 3.0, 0.45), (0.45, 0.5, 0.9), (120, 80, 45), 0),
        Item("picture", "box", (0.03, 2.0, 1.5), (0.04, 0.8, 0.6), (200, 180, 40), 0),
        Item("bed", "box", (6.9, 1.1, 0.3), (1.6, 2.0, 0.6), (40, 80, 190), 1),
        # a wall shelf hanging at 1.0-1.2 m: a low overhang the agent cannot pass under
        Item("wall shelf", "box", (7.7, 4.3, 1.1), (0.5, 0.8, 0.2), (240, 240, 240), 1),
    ]
    return out


def _solid(item: Item) -> trimesh.Trimesh:
    transform = trimesh.transformations.translation_matrix(item.center)
    if item.shape == "cylinder":
        return trimesh.creation.cylinder(radius=item.size[0] / 2, height=item.size[2], sections=24, transform=transform)
    return trimesh.creation.box(extents=item.size, transform=transform)


def _floor() -> trimesh.Trimesh:
    vertices = np.array([[0, 0, 0], [8, 0, 0], [8, 5, 0], [0, 5, 0]], float)
    return trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), process=False)


def _to_file(mesh: trimesh.Trimesh, up: str) -> trimesh.Trimesh:
    mesh = mesh.copy()
    if up == "y":  # sim (x, y, z) -> file (x, z, -y)
        v = mesh.vertices.copy()
        mesh.vertices = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)
    return mesh


def _coloured(mesh: trimesh.Trimesh, rgb) -> trimesh.Trimesh:
    colours = np.tile(np.array([*rgb, 255], np.uint8), (len(mesh.vertices), 1))
    mesh.visual = trimesh.visual.ColorVisuals(mesh, vertex_colors=colours)
    return mesh


def _textured(mesh: trimesh.Trimesh, uv: np.ndarray, image: Image.Image) -> trimesh.Trimesh:
    material = trimesh.visual.material.PBRMaterial(baseColorTexture=image)
    mesh.visual = trimesh.visual.TextureVisuals(uv=uv, material=material)
    return mesh


def checker(size: int = 64, cells: int = 8) -> Image.Image:
    yy, xx = np.indices((size, size)) // (size // cells)
    dark = ((yy + xx) % 2).astype(bool)
    image = np.where(dark[..., None], np.array([150, 110, 70], np.uint8), np.array([210, 180, 140], np.uint8))
    return Image.fromarray(image.astype(np.uint8))


def _glb(meshes: list[trimesh.Trimesh], path: Path) -> None:
    scene = trimesh.Scene()
    for index, mesh in enumerate(meshes):
        scene.add_geometry(mesh, geom_name=f"g{index}", node_name=f"n{index}")
    path.write_bytes(scene.export(file_type="glb"))


def semantic_colour(object_id: int) -> tuple[int, int, int]:
    return ((object_id * 37) % 256, (object_id * 91 + 50) % 256, (object_id * 53 + 100) % 256)


def write_hm3d_home(folder: Path, name: str = "flat", semantic: str = "vertex", up: str = "y") -> Path:
    """The HM3D-Semantics layout; `semantic` paints the semantic mesh by "vertex" colour or by
    "texture" (an atlas with one texel block per object). Returns NAME.glb's path."""
    folder.mkdir(parents=True, exist_ok=True)
    things = items()
    floor_uv = _floor().vertices[:, :2] / 1.0  # a checker repeat per metre
    render = [_textured(_to_file(_floor(), up), floor_uv, checker())]
    render += [_coloured(_to_file(_solid(item), up), item.rgb) for item in things]
    ids = list(range(1, len(things) + 2))  # 1: the floor, then the items in order
    raws = ["floor"] + [item.raw for item in things]
    regions = [-1] + [item.region for item in things]
    geometry = [_to_file(_floor(), up)] + [_to_file(_solid(item), up) for item in things]
    if semantic == "vertex":
        semantic_meshes = [_coloured(mesh, semantic_colour(i)) for mesh, i in zip(geometry, ids)]
    else:
        side = 16
        atlas = np.zeros((side, side, 3), np.uint8)
        semantic_meshes = []
        uvs = []
        for k, i in enumerate(ids):
            row, col = divmod(k, side)
            atlas[row, col] = semantic_colour(i)
            uvs.append(((col + 0.5) / side, 1.0 - (row + 0.5) / side))  # trimesh: v = 1 is the top row
        image = Image.fromarray(atlas)
        semantic_meshes = [_textured(mesh, np.tile(uv, (len(mesh.vertices), 1)), image)
                           for mesh, uv in zip(geometry, uvs)]
    _glb(render, folder / f"{name}.glb")
    _glb(semantic_meshes, folder / f"{name}.semantic.glb")
    lines = ["HM3D Semantic Annotations"]
    for i, raw, region in zip(ids, raws, regions):
        r, g, b = semantic_colour(i)
        lines.append(f'{i},{r:02X}{g:02X}{b:02X},"{raw}",{region}')
    (folder / f"{name}.semantic.txt").write_text("\n".join(lines) + "\n")
    return folder / f"{name}.glb"


def write_plain_home(folder: Path, name: str = "blender_flat", fmt: str = "glb", up: str = "y") -> Path:
    """A plain mesh (no semantic mesh) and this project's NAME.annotation.json."""
    folder.mkdir(parents=True, exist_ok=True)
    things = items()
    meshes = [_coloured(_to_file(_floor(), up), (200, 170, 130))]
    meshes += [_coloured(_to_file(_solid(item), up), item.rgb) for item in things]
    path = folder / f"{name}.{fmt}"
    if fmt == "glb":
        _glb(meshes, path)
    else:
        trimesh.util.concatenate(meshes).export(str(path))
    objects = [
        {"id": f"obj_{k}", "category": item.raw, "center": list(item.center), "size": list(item.size),
         "yaw_deg": 0, "room": "living room" if item.region == 0 else "bedroom"}
        for k, item in enumerate(things) if item.region >= 0
    ]
    (folder / f"{name}.annotation.json").write_text(json.dumps({"version": 1, "objects": objects}))
    return path
