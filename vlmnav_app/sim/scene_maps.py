"""What depends only on a scene (and a few settings), computed once and shared: the occupancy
grid, the success regions of its objects and the goals' geodesic fields.

Every `NavEnv` of the same scene can share one `SceneMaps` (`NavEnv(..., maps=...)`): an
evaluation with several episodes of a scene in flight builds a pybullet world per episode but
these maps once; the console's scene switch back to a scene finds them again. Maps are keyed by
the scene's content digest (not its name or file) and by the settings they depend on
(`MapKey`). With a cache folder (`VLMNAV_CACHE_DIR`, see `disk_cache.py`) the region masks and
goal fields also survive the process: other workers and later runs load them instead of casting
the rays and running the geodesics again.

Thread safety: computing is serialised per key (a lock), so two episodes that want the same
field at once compute it once; reads of finished arrays need no lock (they are never changed).
"""

from __future__ import annotations

import hashlib
import json
import threading
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import numpy as np

from vlmnav_app.scenes.loader import scene_to_dict

from . import disk_cache

_ALL_MAPS: dict[str, "SceneMaps"] = {}  # by scene digest: one per scene per process
_ALL_LOCK = threading.Lock()


@dataclass(frozen=True)
class MapKey:
    """The settings the maps depend on besides the scene's content."""

    cell_m: float
    agent: tuple  # AgentConfig's fields, in order
    success_distance_m: float
    eye_height_m: float

    def digest(self) -> str:
        return hashlib.sha256(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]


@dataclass
class _Maps:
    occupancy: Any = None
    regions: dict[str, np.ndarray] = field(default_factory=dict)  # instance id -> (H, W) bool
    fields: dict[tuple, Any] = field(default_factory=dict)  # sorted instance ids -> GeodesicField
    lock: threading.RLock = field(default_factory=threading.RLock)
    dirty: bool = False  # something was computed that the disk cache does not hold yet


class SceneMaps:
    """The maps of one scene (by content), per `MapKey`."""

    def __init__(self, digest: str):
        self.digest = digest
        self._by_key: dict[MapKey, _Maps] = {}
        self._lock = threading.Lock()
        self.computed = 0  # region masks and fields computed here (not loaded): for tests
        self.loaded = 0  # region masks and fields loaded from the disk cache

    @staticmethod
    def for_scene(scene) -> "SceneMaps":
        """The process's maps for this scene's content (made on first use)."""
        digest = scene_content_digest(scene)
        with _ALL_LOCK:
            if digest not in _ALL_MAPS:
                _ALL_MAPS[digest] = SceneMaps(digest)
            return _ALL_MAPS[digest]

    def _maps(self, key: MapKey) -> _Maps:
        with self._lock:
            if key not in self._by_key:
                self._by_key[key] = _Maps()
            return self._by_key[key]

    def occupancy(self, key: MapKey, build: Callable[[], Any]):
        maps = self._maps(key)
        with maps.lock:
            if maps.occupancy is None:
                self._build(key, maps, build)
            return maps.occupancy

    def region_cache(self, key: MapKey) -> "_SharedRegions":
        return _SharedRegions(self, key, self._maps(key))

    def field(self, key: MapKey, instances: tuple, build: Callable[[], Any]):
        maps = self._maps(key)
        found = maps.fields.get(instances)
        if found is not None:
            return found
        with maps.lock:
            if instances not in maps.fields:
                maps.fields[instances] = build()
                maps.dirty = True
                self.computed += 1
            return maps.fields[instances]

    def save(self) -> None:
        """Write what was computed to the disk cache (if one is set)."""
        for key, maps in list(self._by_key.items()):
            with maps.lock:
                if maps.dirty and maps.occupancy is not None:
                    disk_cache.save_maps(self.digest, key, maps)
                    maps.dirty = False

    def _build(self, key: MapKey, maps: _Maps, build: Callable[..., Any]) -> None:
        """The occupancy grid, from the disk cache's clearance when it has one, and the cached
        region masks and goal fields with it."""
        stored = disk_cache.load_maps(self.digest, key)
        if stored is None:
            maps.occupancy = build()
            maps.dirty = True
            return
        maps.occupancy = build(clearance=stored.clearance)
        if maps.occupancy.clearance is not stored.clearance:  # the grid did not fit: all stale
            maps.dirty = True
            return
        maps.regions.update(stored.regions)
        maps.fields.update(stored.fields(maps.occupancy))
        self.loaded += len(stored.regions) + len(stored.raw_fields)


class _SharedRegions(dict):
    """The dict `SuccessRegions` caches its masks in, shared by every env of a scene."""

    def __init__(self, owner: SceneMaps, key: MapKey, maps: _Maps):
        super().__init__()
        self._owner, self._maps = owner, maps

    def __contains__(self, instance_id) -> bool:
        return instance_id in self._maps.regions

    def __getitem__(self, instance_id):
        return self._maps.regions[instance_id]

    def __setitem__(self, instance_id, mask) -> None:
        with self._maps.lock:
            if instance_id not in self._maps.regions:
                mask.setflags(write=False)
                self._maps.regions[instance_id] = mask
                self._maps.dirty = True
                self._owner.computed += 1


def save_all() -> None:
    """Write every scene's new maps to the disk cache (end of a run, a scene switch)."""
    with _ALL_LOCK:
        everything = list(_ALL_MAPS.values())
    for maps in everything:
        maps.save()


def scene_content_digest(scene) -> str:
    """A digest of a scene's content (not of its file's formatting)."""
    text = json.dumps(scene_to_dict(scene), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
