"""A loaded mesh home on disk, by its content digest: a second load skips reading the meshes,
the semantic transfer and the up-axis search (`scenes/cache_folder.py` says where and how).

What is stored is what `home.build_scene` is given: the soup in the simulator's frame, each
object's triangles, annotations, box and colour, the floor triangles and the other measures
(`home.Measures`), the up axis and the loader's notes.
The digest covers the files' bytes, the options and the loader's code, so an entry is never
stale; anything unreadable is recomputed.
"""

from __future__ import annotations

import numpy as np

from ..cache_folder import read_entry, write_entry
from ..primitive import triple
from .boxes import OrientedBox
from .home import Measures, OwnerSpec
from .soup import MeshSoup

KIND = "mesh_homes"
TEXTS = ("owner", "category", "room", "raw_category", "description")


def save_home(digest: str, soup: MeshSoup, specs, measures: Measures, up: str, notes) -> None:
    """`specs` as `home.measure` returns them (boxes and colours set)."""
    arrays = {
        "positions": soup.positions, "colours": soup.colours, "uvs": soup.uvs, "texture": soup.texture,
        "floor_faces": measures.floor_faces, "up": np.asarray(up), "notes": np.asarray(list(notes) or [""]),
        "ceiling": np.asarray(np.nan if measures.ceiling_cut_m is None else measures.ceiling_cut_m),
        "mean_colours": np.asarray([measures.floor_colour, measures.structure_colour], np.int64),
        "faces": np.concatenate([s.faces for s in specs]).astype(np.int64) if specs else np.zeros(0, np.int64),
        "sizes": np.array([len(s.faces) for s in specs], np.int64),
        "boxes": np.array([[*s.box.center, *s.box.size, s.box.yaw] for s in specs], float).reshape(-1, 7),
        "object_colours": np.array([s.colour for s in specs], np.int64).reshape(-1, 3),
        **{f"text_{key}": np.asarray([getattr(s, key) for s in specs] or [""]) for key in TEXTS},
        **{f"image_{k}": image for k, image in enumerate(soup.textures)},
    }
    write_entry(KIND, digest, arrays)


def load_home(digest: str):
    """(soup, specs, measures, up, notes) as saved, or None."""
    data = read_entry(KIND, digest)
    if data is None:
        return None
    try:
        textures: list[np.ndarray] = []
        while f"image_{len(textures)}" in data:
            textures.append(data[f"image_{len(textures)}"])
        soup = MeshSoup(data["positions"], data["colours"], data["uvs"], data["texture"], tuple(textures))
        offsets = np.concatenate([[0], np.cumsum(data["sizes"])])
        specs = []
        for n in range(len(data["sizes"])):
            box = data["boxes"][n]
            specs.append(OwnerSpec(faces=data["faces"][offsets[n]:offsets[n + 1]],
                                   box=OrientedBox(triple(box[:3]), triple(box[3:6]), float(box[6])),
                                   colour=triple(int(c) for c in data["object_colours"][n]),
                                   **{key: str(data[f"text_{key}"][n]) for key in TEXTS}))
        ceiling = float(data["ceiling"])
        floor_colour, structure_colour = (triple(int(c) for c in row) for row in data["mean_colours"])
        measures = Measures(data["floor_faces"].astype(bool), None if np.isnan(ceiling) else ceiling,
                            floor_colour, structure_colour)
        notes = tuple(str(n) for n in data["notes"] if str(n))
        return soup, specs, measures, str(data["up"]), notes
    except (KeyError, ValueError, IndexError, TypeError):
        return None
