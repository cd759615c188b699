"""Mesh homes: scanned and artist-made apartments as scenes (issue 24).

Contract (stable; other parts build on it):

    from vlmnav_app.scenes.mesh_home import load_mesh_home, is_mesh_reference
    scene = load_mesh_home("homes/00800-TEEsavR23oF.glb", up=None)   # -> scenes.schema.Scene

- `path`: a render mesh `NAME.glb` / `.gltf` / `.obj` / `.ply`; its siblings are found
  (`layout.py`): HM3D-Semantics v0.2 (`NAME.semantic.glb` + `NAME.semantic.txt`) or this
  project's `NAME.annotation.json` (`annotation.py`); a mesh with neither has no objects. Or a
  habitat `NAME.scene_instance.json` (HSSD, ReplicaCAD: `habitat_scene.py`, `instances.py`): its
  stage and object instances from the scene dataset above it. A path may end in `#up=y` / `#up=z`.
- `up`: "y", "z" or None (detected from the large horizontal surfaces, `axis.py`). The result is
  in the simulator's frame: Z-up metres, the ground floor at z = 0; a Y-up file goes through
  `scenes.habitat_frame` (sim (x, y, z) = (hx, -hz, hy)); nothing else moves it (no recentring),
  so a habitat position p in the file lands at `position_to_sim(p) - (0, 0, floor)` where
  `floor` is the ground floor's height in the file (`scene.mesh.parts`' z is already shifted).
- The `Scene` is the same type as a JSON apartment's: `objects` are the annotated objects
  (id `CATEGORY_SEMANTICID` for HM3D, `CATEGORY_INDEX` for a scene instance, the annotation's id otherwise; category through the goal
  resolver's synonyms, else the raw name made a slug), `rooms` the regions, `walls` empty, and
  `scene.mesh` a `home.MeshHome` (its `digest` is the content digest of the files and options;
  `parts` one `Part(shape="mesh")` per owner, which `scenes.parts.scene_parts` returns).
- Bad input raises `SceneError` (a `UserError`: one line, CLI exit 2): malformed files, missing
  textures or siblings, a semantic file that disagrees with its mesh, no floor, over `limits.py`.
"""

from __future__ import annotations

from pathlib import Path

from .layout import MESH_SUFFIXES, is_mesh_reference, split_up, with_up


def load_mesh_home(path: str | Path, up: str | None = None):
    """`load.load_mesh_home`. Imported on first use: trimesh costs seconds to import, and every
    command that only names scenes imports this package (through `scenes.catalog`)."""
    from .load import load_mesh_home as load

    return load(path, up)


__all__ = ["MESH_SUFFIXES", "load_mesh_home", "is_mesh_reference", "split_up", "with_up"]
