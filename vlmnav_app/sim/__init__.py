"""The simulator: a pybullet world rendered from the agent's camera, collision-checked polar
moves with sliding, occupancy and geodesics, success regions and a Gymnasium environment.
See docs/SIMULATOR.md."""

from .camera import CameraConfig
from .env import NavEnv
from .motion import AgentBody, AgentConfig, MoveResult
from .occupancy import GeodesicField, OccupancyGrid
from .regions import RegionConfig, SuccessRegions
from .world import Lighting, PybulletWorld, RayHits

__all__ = [
    "AgentBody",
    "AgentConfig",
    "CameraConfig",
    "GeodesicField",
    "Lighting",
    "MoveResult",
    "NavEnv",
    "OccupancyGrid",
    "PybulletWorld",
    "RayHits",
    "RegionConfig",
    "SuccessRegions",
]
