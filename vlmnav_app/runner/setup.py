"""Building an episode's parts from command-line names: scene, environment, agent."""

from __future__ import annotations

from typing import Any


def resolve_scene(name: str):
    """A bundled scene by name (as `vlmnav-app scenes list` shows it), or a scene file by path."""
    from ..scenes import catalog

    return catalog.load_named(name)


def build_env(scene, *, allow_slide: bool = True, camera: Any = None):
    from ..sim.camera import CameraConfig
    from ..sim.env import NavEnv

    return NavEnv(scene, camera=camera or CameraConfig(), allow_slide=allow_slide)


def build_agent(method: str, backend, settings: Any = None):
    from ..method import make_agent
    from ..method.settings import MethodSettings

    return make_agent(method, settings or MethodSettings(), backend)
