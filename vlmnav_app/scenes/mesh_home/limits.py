"""The limits a mesh home must keep, in one place (docs/SCENES.md, "Bring your own home").

Each stops a home that would load and then exhaust the machine: the GL renderer holds every
triangle and every texture layer, the footprint raster grows with the floor's extent. An HM3D
scan is 0.3-1.5 M triangles and a few dozen textures of 2k pixels; the limits leave room above.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MeshLimits:
    max_file_bytes: int = 1_500_000_000  # any one file of the home
    max_triangles: int = 3_000_000  # the render mesh (and the semantic mesh)
    max_texture_pixels: int = 160_000_000  # all base-colour textures together, as loaded
    texture_side: int = 1024  # every texture is resampled to this square for the GL layers
    max_texture_layers: int = 256
    max_extent_m: float = 100.0  # the home's side, after the up axis is applied
    min_floor_area_m2: float = 1.0  # less upward-facing surface at the floor level: no floor
    max_objects: int = 5000
    max_instances: int = 5000  # object instances of a habitat scene instance (HSSD: a few hundred)


MESH_LIMITS = MeshLimits()
