"""The on-disk cache of scene maps (success-region masks and goal fields) and texture images.

Where: `VLMNAV_CACHE_DIR` if set, else `$XDG_CACHE_HOME/vlmnav` (`~/.cache/vlmnav`);
`VLMNAV_CACHE_DIR=off` turns it off. Entries are named by the scene's content digest, the
settings the maps depend on (`scene_maps.MapKey`) and a digest of the code that computes them, so
a changed scene, setting or algorithm never reads a stale entry. Files are `.npz` read with
`allow_pickle=False` (a cache file is data, never code) and written to a temporary name then
renamed, so a reader never sees half a file and two writers cannot mix theirs. A damaged or
mismatched file is ignored (and recomputed), never an error.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from vlmnav_app.scenes.cache_folder import cache_dir, save_npz_atomic

_CODE = ("occupancy.py", "regions.py", "footprint.py", "motion.py", "scene_maps.py", "disk_cache.py")


@lru_cache(maxsize=1)
def code_digest() -> str:
    here = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in _CODE:
        path = here / name
        if path.exists():
            digest.update(path.read_bytes())
    parts = here.parent / "scenes" / "parts.py"
    digest.update(parts.read_bytes())
    return digest.hexdigest()[:12]


def _maps_path(scene_digest: str, key) -> Path | None:
    folder = cache_dir()
    if folder is None:
        return None
    return folder / "scene_maps" / f"{scene_digest}-{key.digest()}-{code_digest()}.npz"


def save_maps(scene_digest: str, key, maps) -> None:
    path = _maps_path(scene_digest, key)
    if path is None:
        return
    arrays: dict[str, np.ndarray] = {"clearance": maps.occupancy.clearance}
    for n, (instance_id, mask) in enumerate(sorted(maps.regions.items())):
        arrays[f"region_name_{n}"] = np.asarray(instance_id)
        arrays[f"region_{n}"] = mask
    for n, (instances, field) in enumerate(sorted(maps.fields.items())):
        arrays[f"field_names_{n}"] = np.asarray(list(instances) or [""])
        arrays[f"field_region_{n}"] = field.region
        arrays[f"field_{n}"] = field.field
    save_npz_atomic(path, arrays)


@dataclass
class StoredMaps:
    clearance: np.ndarray
    regions: dict[str, np.ndarray]
    raw_fields: dict[tuple, tuple[np.ndarray, np.ndarray]]  # instances -> (region, field)

    def fields(self, occupancy) -> dict:
        from .occupancy import GeodesicField

        return {instances: GeodesicField(grid=occupancy, region=region, field=field)
                for instances, (region, field) in self.raw_fields.items()}


def load_maps(scene_digest: str, key) -> StoredMaps | None:
    """What the cache holds for this scene and key, or None (absent, damaged, another format)."""
    path = _maps_path(scene_digest, key)
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            names = set(data.files)
            stored = StoredMaps(np.asarray(data["clearance"], float), {}, {})
            n = 0
            while f"region_{n}" in names:
                mask = data[f"region_{n}"].astype(bool)
                mask.setflags(write=False)
                stored.regions[str(data[f"region_name_{n}"])] = mask
                n += 1
            n = 0
            while f"field_{n}" in names:
                instances = tuple(str(i) for i in data[f"field_names_{n}"] if str(i))
                stored.raw_fields[instances] = (data[f"field_region_{n}"].astype(bool), data[f"field_{n}"])
                n += 1
            return stored
    except (OSError, ValueError, KeyError):
        return None
