"""A loaded mesh home on disk, by its content digest: a second load skips reading the meshes,
the semantic transfer and the up-axis search (`scenes/cache_folder.py` says where and how).

What is stored is what `home.build_scene` is given: the soup in the simulator's frame, each
object's triangles and annotations, the floor triangles, the up axis and the loader's notes.
The digest covers the files' bytes, the options and the loader's code, so an entry is never
stale; anything unreadable is recomputed.
"""

from __future__ import annotations

import numpy as np

from ..cache_folder import read_entry, write_entry
from .boxes import OrientedBox
from .home import OwnerSpec
from .soup import MeshSoup

KIND = "mesh_homes"


def save_home(digest: str, soup: MeshSoup, specs, floor_faces: np.ndarray, up: str, notes) -> None:
    sizes = np.array([len(s.faces) for s in specs], np.int64)
    boxes = np.array([[*s.box.center, *s.box.size, s.box.yaw] if s.box else [np.nan] * 7 for s in specs], float)
    arrays = {
        "positions": soup.positions, "colours": soup.colours, "uvs": soup.uvs, "texture": soup.texture,
        "floor_faces": floor_faces, "up": np.asarray(up), "notes": np.asarray(list(notes) or [""]),
        "faces": np.concatenate([s.faces for s in specs]).astype(np.int64) if specs else np.zeros(0, np.int64),
        "sizes": sizes, "boxes": boxes.reshape(-1, 7),
        **{f"text_{key}": np.asarray([getattr(s, key) for s in specs] or [""])
           for key in ("owner", "category", "room", "raw_category", "description")},
        **{f"image_{k}": image for k, image in enumerate(soup.textures)},
    }
    write_entry(KIND, digest, arrays)


def load_home(digest: str):
    """(soup, specs, floor_faces, up, notes) as saved, or None."""
    data = read_entry(KIND, digest)
    if data is None:
        return None
    try:
        textures = []
        while f"image_{len(textures)}" in data:
            textures.append(data[f"image_{len(textures)}"])
        soup = MeshSoup(data["positions"], data["colours"], data["uvs"], data["texture"], tuple(textures))
        offsets = np.concatenate([[0], np.cumsum(data["sizes"])])
        specs = []
        for n in range(len(data["sizes"])):
            box = data["boxes"][n]
            text = {key: str(data[f"text_{key}"][n]) for key in ("owner", "category", "room", "raw_category", "description")}
            specs.append(OwnerSpec(faces=data["faces"][offsets[n]:offsets[n + 1]],
                                   box=None if np.isnan(box[0]) else OrientedBox(tuple(box[:3]), tuple(box[3:6]), float(box[6])),
                                   **text))
        notes = tuple(str(n) for n in data["notes"] if str(n))
        return soup, specs, data["floor_faces"].astype(bool), str(data["up"]), notes
    except (KeyError, ValueError, IndexError):
        return None
