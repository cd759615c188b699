"""The simulator: a pybullet world rendered from the agent's camera, collision-checked polar
moves with sliding, occupancy and geodesics, success regions and a Gymnasium environment.
See docs/SIMULATOR.md."""

from .camera import CameraConfig
from .world import Lighting, PybulletWorld, RayHits

__all__ = ["CameraConfig", "Lighting", "PybulletWorld", "RayHits"]
