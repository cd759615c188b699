"""What only the evaluation needs around the core's composition root (`vlmnav_app.core.build`):
per-episode seeds, the code digest, scene digests and the per-process environment pool.
"""

from __future__ import annotations

import threading
import zlib
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import Any, Iterator

from .settings import EvalSettings
from ..core.build import build_env, resolve_scene
from ..sim.scene_maps import SceneMaps


def episode_seed(base_seed: int, episode_id: str) -> int:
    """A per-episode seed that does not depend on the order (or the process) episodes run in."""
    return zlib.crc32(f"{base_seed}:{episode_id}".encode()) & 0x7FFFFFFF


@lru_cache(maxsize=1)
def code_digest() -> str:
    """A digest of this installation's Python sources: episodes run by different code carry
    different digests, so a resumed run that mixes code versions can say so."""
    import hashlib

    package = Path(__file__).resolve().parent.parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:12]


class WorkerResources:
    """Per-process environments: a pool per scene name, one environment per episode in flight.

    An environment holds one episode's state (pose, goal, path), so episodes running at once
    (`eval --concurrency N`) each lease their own; a returned one is reused by the next episode
    of its scene, so a sequential run builds one per scene, as before. Every environment of a
    scene shares that scene's maps (occupancy, success regions, goal fields: `sim/scene_maps.py`),
    and the scene's pybullet world: the world's geometry is static, and a render or a ray cast
    depends only on the pose it is given, so envs of one scene share one world (pybullet holds
    the GIL for the whole of each call, so two threads' calls never interleave inside one; the
    lock in `SharedWorld` makes that explicit for any renderer). The second env of a scene
    costs almost nothing, and 64 episodes in flight hold one world per scene, not 64.
    """

    def __init__(self, settings: EvalSettings, base_dir: Path | None):
        self.settings = settings
        self.base_dir = base_dir
        self.scenes: dict[str, Any] = {}
        self.maps: dict[str, Any] = {}
        self._free: dict[str, list[Any]] = {}
        self._all: list[Any] = []
        self._lock = threading.Lock()
        self._scene_locks: dict[str, threading.Lock] = {}
        self._worlds: dict[str, Any] = {}

    def _build(self, scene_name: str):
        """A new env of `scene_name`; the scene's first also builds the world all of them share."""
        with self._lock:
            lock = self._scene_locks.setdefault(scene_name, threading.Lock())
        with lock:  # one load and one world per scene, even when several episodes start at once
            if scene_name not in self.scenes:
                scene = resolve_scene(scene_name, self.base_dir)
                self.maps[scene_name] = SceneMaps.for_scene(scene)
                self.scenes[scene_name] = scene
            scene, maps, world = self.scenes[scene_name], self.maps[scene_name], self._worlds.get(scene_name)
            env = build_env(scene, self.settings.episode, maps=maps,
                            world=SharedWorld(world) if world is not None else None)
            if world is None:  # the pool owns the world from now on (close() closes it)
                world, env.world, env._owns_world = env.world, SharedWorld(env.world), False
                self._worlds[scene_name] = world
        with self._lock:
            self._all.append(env)
        return env

    @contextmanager
    def env(self, scene_name: str) -> Iterator[Any]:
        """Lease an environment of `scene_name` for one episode."""
        with self._lock:
            free = self._free.setdefault(scene_name, [])
            env = free.pop() if free else None
        if env is None:
            env = self._build(scene_name)
        try:
            yield env
        finally:
            with self._lock:
                self._free[scene_name].append(env)

    @property
    def built(self) -> int:
        """How many environments were built (one per scene per episode in flight at most)."""
        return len(self._all)

    def close(self) -> None:
        with self._lock:
            envs, self._all, self._free = self._all, [], {}
        for env in envs:
            close = getattr(env, "close", None)
            if close:
                close()
        worlds, self._worlds = self._worlds, {}
        for world in worlds.values():
            world.close()


class SharedWorld:
    """A scene's world as a second env sees it: the same object, one render or ray batch at a
    time across threads, and never closed by the borrowing env."""

    _locks: dict[int, threading.Lock] = {}
    _locks_guard = threading.Lock()

    def __init__(self, world):
        self._world = world
        with SharedWorld._locks_guard:
            self._lock = SharedWorld._locks.setdefault(id(world), threading.Lock())

    def render(self, *args, **kwargs):
        with self._lock:
            return self._world.render(*args, **kwargs)

    def cast_rays(self, *args, **kwargs):
        with self._lock:
            return self._world.cast_rays(*args, **kwargs)

    def close(self) -> None:
        pass  # the owner's env closes it

    def __getattr__(self, name):
        return getattr(self._world, name)
