"""The scene for the 3D view as an unlit glTF whose shading is baked into its vertex colours.

A browser without a GPU draws WebGL in software, where a lit (PBR) scene under several lights
costs ~140 ms per frame at the console's size and every step redraws it a few times. An unlit
material (glTF's KHR_materials_unlit, MeshBasicMaterial in three.js) with a fixed light baked
into each face's colour looks much the same from above and halves that cost (measured in
docs/BENCHMARKS.md, "Console"). The geometry is the simulator's own: `scenes.meshes.scene_mesh`.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

import numpy as np

if TYPE_CHECKING:  # trimesh is imported where a scene is shaded
    from trimesh.visual import ColorVisuals

UNLIT = "KHR_materials_unlit"


@dataclass(frozen=True)
class BakedLight:
    """Face colour = base colour * (ambient + diffuse * max(0, normal . direction))."""

    direction: tuple[float, float, float] = (0.35, 0.55, 1.0)  # from above, a little from +x+y
    ambient: float = 0.5
    diffuse: float = 0.5

    def shade(self, normals: np.ndarray) -> np.ndarray:
        towards = np.asarray(self.direction, dtype=np.float64)
        towards = towards / np.linalg.norm(towards)
        return self.ambient + self.diffuse * np.clip(normals @ towards, 0.0, 1.0)


def shaded_glb(mesh, light: BakedLight = BakedLight()) -> bytes:
    """Binary glTF of `mesh` (a vertex- or face-coloured trimesh) with `light` baked into flat
    face colours and an unlit material."""
    import trimesh

    base = np.asarray(mesh.visual.face_colors, dtype=np.float64)  # (F, 4) RGBA 0..255
    colors = base.copy()
    colors[:, :3] = np.clip(base[:, :3] * light.shade(mesh.face_normals)[:, None], 0.0, 255.0)
    colors = np.rint(colors).astype(np.uint8)
    # Flat shading needs a face's own vertices; corners with the same position and colour (the
    # two triangles of a box side) are shared again, which keeps the file near its lit size.
    corners = mesh.vertices[mesh.faces].reshape(-1, 3).astype(np.float32)
    corner_colors = np.repeat(colors, 3, axis=0)
    keys = np.concatenate([corners.view(np.uint32), corner_colors.astype(np.uint32)], axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    flat = trimesh.Trimesh(corners[first], inverse.reshape(-1, 3), process=False)
    # A Trimesh built without visuals gets ColorVisuals; export to "glb" returns the file's bytes.
    cast("ColorVisuals", flat.visual).vertex_colors = corner_colors[first]
    return with_unlit_material(cast(bytes, flat.export(file_type="glb")))


def with_unlit_material(glb: bytes) -> bytes:
    """The same GLB with one unlit, white, vertex-coloured material on every primitive."""
    magic, version, _length = struct.unpack_from("<4sII", glb, 0)
    json_length, chunk_type = struct.unpack_from("<I4s", glb, 12)
    if magic != b"glTF" or chunk_type != b"JSON":
        raise ValueError("not a binary glTF with a leading JSON chunk")
    document = json.loads(glb[20:20 + json_length])
    binary_chunks = glb[20 + json_length:]
    document["materials"] = [{
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0,
                                 "roughnessFactor": 1.0},
        "extensions": {UNLIT: {}},
    }]
    document["extensionsUsed"] = sorted(set(document.get("extensionsUsed", [])) | {UNLIT})
    for mesh in document.get("meshes", []):
        for primitive in mesh["primitives"]:
            primitive["material"] = 0
    text = json.dumps(document, separators=(",", ":")).encode("utf-8")
    text += b" " * (-len(text) % 4)  # chunks are 4-byte aligned; JSON pads with spaces
    body = struct.pack("<I4s", len(text), b"JSON") + text + binary_chunks
    return struct.pack("<4sII", magic, version, 12 + len(body)) + body
