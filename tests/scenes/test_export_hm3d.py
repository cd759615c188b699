"""`scenes export NAME --format glb`: our apartments in the HM3D-Semantics v0.2 layout.

Each bundled apartment is exported once (module fixture) and read back with trimesh and a
regex of the published semantic.txt layout (not with the exporter's own code): the render
mesh holds the simulator's geometry in glTF's Y-up frame with its colours, the semantic mesh
paints each object's surfaces in its row's colour, the rows name every object with its room.
"""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import trimesh

from vlmnav_app.cli import main
from vlmnav_app.core.build import build_env
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.evaluation.runner import bundled_episodes_dir, evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.scenes.catalog import list_scenes, load_named
from vlmnav_app.scenes.export_hm3d import export_scene
from vlmnav_app.scenes.meshes import scene_meshes
from vlmnav_app.scenes.mesh_home import load_mesh_home
from vlmnav_app.scenes.schema import OBJECTNAV_CATEGORIES
from vlmnav_app.types import Goal

ROW = re.compile(r'^(\d+),([0-9A-F]{6}),"([^"]*)",(-?\d+)$')


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    out = tmp_path_factory.mktemp("hm3d")
    done = {}
    for name in list_scenes():
        scene = load_named(name)
        meshes = scene_meshes(scene)
        export_scene(scene, out, name, meshes=meshes)
        done[name] = (out / name, scene, meshes)
    return done


def _rows(folder: Path, name: str) -> list[tuple[int, tuple[int, int, int], str, int]]:
    lines = (folder / f"{name}.semantic.txt").read_text(encoding="utf-8").splitlines()
    assert lines[0] == "HM3D Semantic Annotations"
    rows = []
    for line in lines[1:]:
        match = ROW.match(line)
        assert match, line
        hex_color = match.group(2)
        color = tuple(int(hex_color[i:i + 2], 16) for i in (0, 2, 4))
        rows.append((int(match.group(1)), color, match.group(3), int(match.group(4))))
    return rows


def _glb(path: Path):
    return trimesh.load(io.BytesIO(path.read_bytes()), file_type="glb", process=False)


def _to_sim(vertices) -> np.ndarray:
    """glTF Y-up -> Z-up, written out here: (x, y, z) -> (x, -z, y)."""
    v = np.asarray(vertices)
    return np.column_stack([v[:, 0], -v[:, 2], v[:, 1]])


@pytest.mark.parametrize("name", list_scenes())
def test_render_mesh_is_the_simulators_geometry_y_up(exports, name):
    folder, scene, meshes = exports[name]
    loaded = _glb(folder / f"{name}.glb")
    assert set(loaded.geometry) == set(meshes)
    for owner, mesh in meshes.items():
        back = loaded.geometry[owner]
        assert len(back.vertices) == len(mesh.vertices)
        assert np.allclose(_to_sim(back.vertices), mesh.vertices, atol=1e-5)
        assert np.array_equal(back.visual.vertex_colors, mesh.visual.vertex_colors)
    # Y is up: the floors' tops are at height 0, the walls rise along +Y.
    everything = np.vstack([g.vertices for g in loaded.geometry.values()])
    assert everything[:, 1].max() == pytest.approx(max(w.height for w in scene.walls), abs=1e-4)
    assert everything[:, 1].min() == pytest.approx(-0.05, abs=1e-4)


@pytest.mark.parametrize("name", list_scenes())
def test_semantic_rows_name_every_object_with_its_room(exports, name):
    folder, scene, _ = exports[name]
    rows = _rows(folder, name)
    ids = [r[0] for r in rows]
    assert ids == list(range(1, len(rows) + 1))
    assert len({r[1] for r in rows}) == len(rows)  # one colour per id
    assert (0, 0, 0) not in {r[1] for r in rows}
    room_index = {room.id: i for i, room in enumerate(scene.rooms)}
    objects = [r for r in rows if r[2] not in ("floor", "wall")]
    assert [r[2] for r in objects] == [o.category.replace("_", " ") for o in scene.objects]
    assert [r[3] for r in objects] == [room_index[o.room] for o in scene.objects]
    assert sorted(r[3] for r in rows if r[2] == "floor") == list(range(len(scene.rooms)))
    assert sum(r[2] == "wall" for r in rows) == len(scene.walls)
    assert all(0 <= r[3] < len(scene.rooms) for r in rows)


@pytest.mark.parametrize("name", list_scenes())
def test_semantic_mesh_paints_each_object_in_its_colour(exports, name):
    folder, scene, by_owner = exports[name]
    meshes = list(by_owner.values())
    rows = _rows(folder, name)
    loaded = _glb(folder / f"{name}.semantic.glb")
    semantic = trimesh.util.concatenate(list(loaded.geometry.values()))
    colors = semantic.visual.vertex_colors[:, :3]
    assert len(semantic.vertices) == sum(len(m.vertices) for m in meshes)
    by_color = {row[1]: row for row in rows}
    seen = {tuple(int(c) for c in color) for color in np.unique(colors, axis=0)}
    assert seen == set(by_color)  # every surface belongs to a row, every row has surfaces
    # Each object's surfaces stay inside its footprint's box (turned into the sim frame).
    for row, obj in zip([r for r in rows if r[2] not in ("floor", "wall")], scene.objects):
        points = _to_sim(semantic.vertices[np.all(colors == row[1], axis=1)])
        reach = np.hypot(obj.size[0], obj.size[1]) / 2 + 1e-3
        assert np.all(np.hypot(points[:, 0] - obj.position[0], points[:, 1] - obj.position[1]) <= reach), obj.id
        assert points[:, 2].max() <= obj.size[2] + 0.05


@pytest.mark.parametrize("name", list_scenes())
def test_import_of_an_export_gives_back_the_objects_and_regions(exports, name):
    """The mesh-home loader reads the export back: the same objects (category, footprint
    centre within 2 cm, height) in the same regions (room k of the file is region k). Room
    types are not in the HM3D layout: the loader infers them, so they are not compared."""
    folder, scene, _ = exports[name]
    home = load_mesh_home(folder / f"{name}.glb")
    assert len(home.rooms) == len(scene.rooms)
    ours = {room.id: i for i, room in enumerate(scene.rooms)}
    theirs = {room.id: i for i, room in enumerate(home.rooms)}
    assert len(home.objects) == len(scene.objects)
    for original in scene.objects:
        same = [o for o in home.objects if o.category == original.category]
        back = min(same, key=lambda o: math.dist(o.position, original.position))
        assert math.dist(back.position, original.position) < 0.02, original.id
        assert back.size[2] == pytest.approx(original.size[2], abs=0.02), original.id
        assert theirs[back.room] == ours[original.room], original.id


def test_cli_writes_the_layout_and_refuses_to_overwrite(tmp_path, capsys):
    command = ["scenes", "export", "compact_flat", "--format", "glb", "--out", str(tmp_path)]
    assert main(command) == 0
    assert sorted(p.name for p in (tmp_path / "compact_flat").iterdir()) == [
        "compact_flat.glb", "compact_flat.semantic.glb", "compact_flat.semantic.txt"]
    capsys.readouterr()
    assert main(command) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("error:") and "--force" in error and "\n" not in error
    assert main([*command[:-1], str(tmp_path / "nowhere")]) == 2
    assert "does not exist" in capsys.readouterr().err
    home = tmp_path / "compact_flat" / "compact_flat.glb"
    assert main(["scenes", "export", str(home), "--out", str(tmp_path)]) == 2
    assert "is a mesh home" in capsys.readouterr().err


def test_a_generated_apartment_exports_under_its_file_stem(tmp_path):
    from vlmnav_app.scenes.generate import GeneratorSettings, generate_scene_json

    scene_file = tmp_path / "my flat.json"
    scene_file.write_text(generate_scene_json(5, GeneratorSettings()), encoding="utf-8")
    result = export_scene(load_named(scene_file), tmp_path, "my_flat")
    assert [p.name for p in result.paths] == ["my_flat.glb", "my_flat.semantic.glb", "my_flat.semantic.txt"]
    assert len(_rows(result.folder, "my_flat")) == len(result.objects)


# ------------------------------------------------------------------ the simulator on an export

CELL_M = 0.05  # the occupancy grid's cell (sim/occupancy.py's default)


@pytest.fixture(scope="module")
def compact_envs(exports):
    """compact_flat and its export in the simulator (one env each, for the tests below)."""
    folder, scene, _ = exports["compact_flat"]
    settings = EpisodeSettings()
    envs = build_env(scene, settings), build_env(load_named(folder / "compact_flat.glb"), settings)
    yield envs
    for env in envs:
        env.close()


def test_geodesics_on_an_export_match_the_apartments(exports, compact_envs):
    """Geodesic distances to each ObjectNav category's success region, at 80 seeded points
    navigable in both: the same reachability, within one cell at the median and at the 90th
    percentile, and at most 1.5 cells anywhere. Measured 2026-12-22 on compact_flat with the
    raster's exact obstacle distance (360ace3): reachability equal at every point, medians
    0.005-0.033 m, 90th percentiles 0.023-0.050 m, max 0.026-0.060 m (1.2 cells: the mesh
    raster's grid starts 1.5 cells off the apartment's); before it, max 0.12 m (2.4 cells)."""
    original, imported = compact_envs
    scene = exports["compact_flat"][1]
    rng = np.random.default_rng(0)
    x0, y0, x1, y1 = scene.bounds()
    points = []
    while len(points) < 80:
        x, y = rng.uniform(x0, x1), rng.uniform(y0, y1)
        if original.occupancy.is_navigable(x, y) and imported.occupancy.is_navigable(x, y):
            points.append((x, y))
    categories = sorted({o.category for o in scene.objects} & set(OBJECTNAV_CATEGORIES))
    assert len(categories) == 6
    for category in categories:
        goal = Goal(kind="object", text=category, category=category)
        ours, theirs = original.goal_field(goal), imported.goal_field(goal)
        a = np.array([ours.distance(*p) for p in points])
        b = np.array([theirs.distance(*p) for p in points])
        both = np.isfinite(a) & np.isfinite(b)
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), category
        assert np.median(np.abs(a[both] - b[both])) <= CELL_M, category
        assert np.percentile(np.abs(a[both] - b[both]), 90) <= CELL_M, category
        assert np.max(np.abs(a[both] - b[both])) <= 1.5 * CELL_M, category


def _episodes_file(folder: Path, scene: str, ids: list[str], tag: str) -> Path:
    bundled = json.loads((bundled_episodes_dir() / "objectnav_v1.json").read_text())
    chosen = [{**e, "scene": scene} for e in bundled["episodes"] if e["id"] in ids]
    path = folder / f"{tag}_episodes.json"
    path.write_text(json.dumps({**bundled, "scenes": {}, "episodes": chosen}))
    return path


def test_eval_on_an_export_gives_the_same_success(exports, tmp_path):
    """The same bundled ObjectNav episodes on compact_flat and on its export, with the oracle."""
    folder = exports["compact_flat"][0].parent
    ids = ["compact_flat-001", "compact_flat-005"]
    results = {}
    for tag, scene in (("json", "compact_flat"), ("glb", "compact_flat/compact_flat.glb")):
        path = _episodes_file(folder, scene, ids, tag)
        settings = EvalSettings.of(task="objectnav", method="vlmnav", vlm="oracle", episode_file=str(path),
                                replay_images=False)
        result = evaluate(settings, tmp_path / tag, progress=False, print_table=False)
        records = [json.loads(line) for line in (result.run_dir / "episodes.jsonl").read_text().splitlines()]
        results[tag] = (result.summary["sr"], {r["episode_id"]: (r["status"], r["success"]) for r in records})
    assert results["json"] == results["glb"]
    assert results["json"][0] == 1.0


def test_every_bundled_start_is_navigable_on_the_export(compact_envs):
    """compact_flat-000's start is 0.175 m from the walls (radius 0.17): it measured 0.15 m on
    the export while the raster's distance ran to the marked cells' edges (issue 24)."""
    original, imported = compact_envs
    bundled = json.loads((bundled_episodes_dir() / "objectnav_v1.json").read_text())
    starts = [e["start"] for e in bundled["episodes"] if e["scene"] == "compact_flat"]
    assert all(original.body.is_free(s["x"], s["y"]) for s in starts)
    assert all(imported.body.is_free(s["x"], s["y"]) for s in starts)
