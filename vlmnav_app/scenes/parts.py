"""One scene -> one list of primitive parts. The only geometry description in the product.

pybullet (the agent's camera and collisions) and trimesh / viser (the human's 3D view) both
consume `scene_parts(scene)`; nothing else describes geometry.
"""

from __future__ import annotations

import math

from .furniture import object_parts
from .primitive import Part, rgb01
from .schema import Material, Scene, Wall

DOOR_HEIGHT = 2.05  # metres; the lintel above a door opening starts here
FLOOR_THICKNESS = 0.05


def floor_parts(scene: Scene) -> list[Part]:
    parts = []
    for room in scene.rooms:
        x0, y0, x1, y1 = room.bounds
        parts.append(
            Part(
                shape="box",
                size=(x1 - x0, y1 - y0, FLOOR_THICKNESS),
                position=((x0 + x1) / 2, (y0 + y1) / 2, -FLOOR_THICKNESS / 2),
                yaw=0.0,
                color=rgb01(room.floor.color),
                owner=f"floor:{room.id}",
                category="floor",
                texture=room.floor.texture,
                texture_scale=room.floor.texture_scale,
            )
        )
    return parts


def _wall_box(wall: Wall, s0: float, s1: float, z0: float, z1: float, owner: str) -> Part:
    """A box covering [s0, s1] metres along the wall and [z0, z1] in height."""
    (ax, ay), (bx, by) = wall.start, wall.end
    length = math.hypot(bx - ax, by - ay)
    ux, uy = (bx - ax) / length, (by - ay) / length
    mid = (s0 + s1) / 2
    material: Material = wall.material
    return Part(
        shape="box",
        size=(s1 - s0, wall.thickness, z1 - z0),
        position=(ax + ux * mid, ay + uy * mid, (z0 + z1) / 2),
        yaw=math.atan2(uy, ux),
        color=rgb01(material.color),
        owner=owner,
        category="wall",
        texture=material.texture,
        texture_scale=material.texture_scale,
    )


def wall_parts(scene: Scene) -> list[Part]:
    """Walls as boxes, split around door openings, with a lintel above each opening.

    Wall boxes are extended by half their thickness at both ends so that corners close.
    """
    parts = []
    for index, wall in enumerate(scene.walls):
        owner = f"wall:{index}"
        length = math.hypot(wall.end[0] - wall.start[0], wall.end[1] - wall.start[1])
        cursor = -wall.thickness / 2
        for door in sorted(wall.doors, key=lambda d: d.offset):
            if door.offset > cursor:
                parts.append(_wall_box(wall, cursor, door.offset, 0.0, wall.height, owner))
            top = min(DOOR_HEIGHT, wall.height)
            if wall.height > top:
                parts.append(
                    _wall_box(wall, door.offset, door.offset + door.width, top, wall.height, owner)
                )
            cursor = door.offset + door.width
        end = length + wall.thickness / 2
        if end > cursor:
            parts.append(_wall_box(wall, cursor, end, 0.0, wall.height, owner))
    return parts


def scene_parts(scene: Scene) -> list[Part]:
    """Every solid of the scene: floors, walls, then each object's furniture parts; a mesh
    home's own parts (one triangle mesh per owner)."""
    if scene.mesh is not None:
        return list(scene.mesh.parts)
    parts = floor_parts(scene) + wall_parts(scene)
    for obj in scene.objects:
        parts.extend(object_parts(obj))
    return parts


__all__ = ["DOOR_HEIGHT", "FLOOR_THICKNESS", "Part", "floor_parts", "rgb01", "scene_parts", "wall_parts"]
