"""The simulator: a pybullet world rendered from the agent's camera, collision-checked polar
moves with sliding, occupancy and geodesics, success regions and a Gymnasium environment.
See docs/SIMULATOR.md.

Names are imported lazily, so that `vlmnav_app.sim.cli` (and `vlmnav-app --help`) does not
load pybullet.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "CameraConfig": "camera",
    "NavEnv": "env",
    "AgentBody": "motion",
    "AgentConfig": "motion",
    "MoveResult": "motion",
    "GeodesicField": "occupancy",
    "OccupancyGrid": "occupancy",
    "RegionConfig": "regions",
    "SuccessRegions": "regions",
    "Lighting": "world",
    "PybulletWorld": "world",
    "RayHits": "world",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return __all__
