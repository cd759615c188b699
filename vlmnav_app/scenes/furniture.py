"""Furniture built from primitives: one builder per category. (Placeholder: a single box per
object until the per-category builders land.)"""

from __future__ import annotations

import math

from .parts import Part, rgb01
from .schema import ObjectInstance


def object_parts(obj: ObjectInstance) -> list[Part]:
    w, d, h = obj.size
    return [
        Part(
            shape="box",
            size=(w, d, h),
            position=(obj.position[0], obj.position[1], h / 2),
            yaw=math.radians(obj.yaw_deg),
            color=rgb01(obj.color),
            owner=obj.id,
            category=obj.category,
        )
    ]
