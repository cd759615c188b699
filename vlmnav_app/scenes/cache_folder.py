"""Where the product's disk caches live, and their one way to write and read an entry.

`VLMNAV_CACHE_DIR` if set, else `$XDG_CACHE_HOME/vlmnav` (`~/.cache/vlmnav`);
`VLMNAV_CACHE_DIR=off` turns caching off. Entries are `.npz` files read with
`allow_pickle=False` (a cache file is data, never code), written to a temporary name then
renamed (a reader never sees half a file); a damaged entry reads as absent, never as an error.
Used by the scene maps (`sim/disk_cache.py`) and mesh homes (`scenes/mesh_home/cache.py`).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np


def cache_dir() -> Path | None:
    value = os.environ.get("VLMNAV_CACHE_DIR", "").strip()
    if value.lower() in ("off", "0", "none"):
        return None
    if value:
        return Path(value)
    base = os.environ.get("XDG_CACHE_HOME", "").strip() or str(Path.home() / ".cache")
    return Path(base) / "vlmnav"


def entry_path(kind: str, name: str) -> Path | None:
    folder = cache_dir()
    return None if folder is None else folder / kind / f"{name}.npz"


def write_entry(kind: str, name: str, arrays: dict[str, np.ndarray]) -> None:
    path = entry_path(kind, name)
    if path is not None:
        save_npz_atomic(path, arrays)


def save_npz_atomic(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """`arrays` as one .npz at `path`, written beside it and renamed into place, so a reader
    never sees half a file; a disk that refuses is ignored."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "wb") as handle:
            # numpy's stub lets **kwds fill allow_pickle (a bool) too; these keys are array names
            np.savez(handle, **arrays)  # type: ignore[arg-type]
        os.replace(tmp, path)
    except OSError:
        pass  # a read-only or full disk: the cache is an optimisation, never a failure


def read_entry(kind: str, name: str) -> dict[str, np.ndarray] | None:
    path = entry_path(kind, name)
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, KeyError, EOFError):
        return None
