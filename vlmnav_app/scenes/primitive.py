"""`Part`, the primitive solid every geometry is made of (scene_parts' floors and walls,
furniture.py's pieces, a mesh home's meshes), below both so that neither imports the other."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Literal, TypeVar

T = TypeVar("T")


@dataclass(frozen=True)
class Part:
    """A primitive solid in world coordinates.

    size: full extents along the part's local x, y, z. A cylinder's axis is local z and its
          radius is size[0] / 2; a sphere's radius is size[0] / 2.
    position: centre of the solid (world, metres). yaw: rotation about world z (radians).
    owner: the scene object id the part belongs to ("floor:<room id>" and "wall:<n>" for
           structure); all parts of one owner form one pybullet body / one instance id.
    category: the owner's category ("floor", "wall", "sofa", ...).
    """

    shape: Literal["box", "cylinder", "sphere", "mesh"]
    size: tuple[float, float, float]
    position: tuple[float, float, float]
    yaw: float
    color: tuple[float, float, float]  # 0..1
    owner: str
    category: str
    texture: str | None = None
    texture_scale: float = 1.0
    # shape "mesh": the owner's triangles (`scenes.mesh_home.home.MeshGeometry`); size, position
    # and yaw are then its oriented box
    mesh: Any = None


def rgb01(color: tuple[int, int, int]) -> tuple[float, float, float]:
    return (color[0] / 255.0, color[1] / 255.0, color[2] / 255.0)


def triple(values: Iterable[T]) -> tuple[T, T, T]:
    """Three values (a size, a position, a colour) as the 3-tuple the type says, each as it
    is (no conversion); any other count raises ValueError."""
    a, b, c = values
    return a, b, c
