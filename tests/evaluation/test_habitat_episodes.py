"""Habitat's episode sets (ObjectNav v1/v2, GOAT-Bench) read into the product's episodes.

The fixture files are written here by hand after habitat-lab's and GOAT-Bench's published
layout (`episodes` with `scene_id`, `start_position`, `start_rotation` [x, y, z, w], ...;
`goals_by_category` / `goals` keyed by the scene file's name and the category), with habitat
coordinates worked out from the simulator's by hand: habitat (x, y, z) = (sx, sz, -sy), and a
heading phi about +Y looks along sim yaw phi + pi/2. The scene folder holds our own JSON
apartment under the scene id's stem (the reader's last candidate), so these tests do not
depend on the mesh-home loader.
"""

from __future__ import annotations

import gzip
import io
import json
import math
import shutil
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from vlmnav_app.cli import main
from vlmnav_app.errors import UserError
from vlmnav_app.evaluation import habitat_files
from vlmnav_app.evaluation.episode_io import load_episode_set
from vlmnav_app.evaluation.habitat_episodes import read_habitat_episodes
from vlmnav_app.scenes.catalog import bundled_dir, load_named
from vlmnav_app.scenes.export_hm3d import export_scene

SCENE_ID = "hm3d/val/00001-compact/compact_flat.basis.glb"
SCENE_FILE = "compact_flat.basis.glb"


def habitat_position(x: float, y: float, z: float = 0.0) -> list[float]:
    return [x, z, -y]


def habitat_rotation(yaw: float) -> list[float]:
    phi = yaw - math.pi / 2
    return [0.0, math.sin(phi / 2), 0.0, math.cos(phi / 2)]


def object_goal(obj, object_id) -> dict:
    x, y = obj.position
    return {"object_id": object_id, "object_name": f"{obj.category}_{object_id}", "object_category": obj.category,
            "position": habitat_position(x, y, obj.size[2] / 2), "view_points": []}


# (episode id, start x, y, yaw, habitat category); the last start is inside the sofa.
STARTS = [("0", 3.5, 3.0, 0.3, "tv_monitor"), ("1", 6.9, 3.7, -2.0, "toilet"), ("2", 7.0, 2.0, 1.0, "bed"),
          ("3", 2.3, 0.52, 0.0, "chair")]


@pytest.fixture(scope="module")
def scene():
    return load_named("compact_flat")


@pytest.fixture
def scene_dir(tmp_path) -> Path:
    folder = tmp_path / "scenes"
    folder.mkdir()
    shutil.copy(bundled_dir() / "compact_flat.json", folder / "compact_flat.json")
    return folder


def objectnav_document(scene, starts=STARTS, scene_id=SCENE_ID) -> dict:
    habitat_names = {"tv": "tv_monitor"}
    goals_by_category = {}
    scene_file = scene_id.rsplit("/", 1)[-1]
    for obj in scene.objects:
        name = habitat_names.get(obj.category, obj.category)
        if name in ("tv_monitor", "toilet", "bed", "chair", "sofa", "plant"):
            goals_by_category.setdefault(f"{scene_file}_{name}", []).append(object_goal(obj, len(goals_by_category) + 40))
    episodes = [
        {"episode_id": eid, "scene_id": scene_id, "start_position": habitat_position(x, y),
         "start_rotation": habitat_rotation(yaw), "info": {"geodesic_distance": 3.2, "euclidean_distance": 2.9},
         "goals": [], "start_room": None, "shortest_paths": None, "object_category": category}
        for eid, x, y, yaw, category in starts
    ]
    return {"episodes": episodes, "goals_by_category": goals_by_category,
            "category_to_task_category_id": {"chair": 0, "bed": 1, "plant": 2, "toilet": 3, "tv_monitor": 4, "sofa": 5}}


def write(path: Path, document, zipped: bool = True) -> Path:
    text = json.dumps(document).encode()
    path.write_bytes(gzip.compress(text) if zipped else text)
    return path


def test_objectnav_starts_and_goals_land_where_the_file_says(tmp_path, scene_dir, scene):
    path = write(tmp_path / "val.json.gz", objectnav_document(scene))
    conversion = read_habitat_episodes(path, scene_dir)
    assert conversion.task == "objectnav"
    episodes = {e.id: e for e in conversion.episode_set.episodes}
    assert list(episodes) == [s[0] for s in STARTS]
    for eid, x, y, yaw, _ in STARTS:
        start = episodes[eid].start
        assert (start.x, start.y) == pytest.approx((x, y), abs=1e-9)
        assert math.cos(start.yaw) == pytest.approx(math.cos(yaw), abs=1e-9)
        assert math.sin(start.yaw) == pytest.approx(math.sin(yaw), abs=1e-9)
        assert Path(episodes[eid].scene) == (scene_dir / "compact_flat.json").resolve()
    assert [episodes[s[0]].goals[0].category for s in STARTS] == ["tv", "toilet", "bed", "chair"]
    # Every goal position of the file is an object of its category in the home, in the sim frame.
    for eid, subtasks in conversion.file_goals.items():
        for goal in subtasks[0]:
            objects = [o for o in scene.objects if o.category == goal.category]
            assert min(math.dist(o.position, goal.position[:2]) for o in objects) < 1e-9
    assert conversion.notes == []


def test_goals_in_another_frame_are_said_to_disagree(tmp_path, scene_dir, scene):
    document = objectnav_document(scene)
    for goals in document["goals_by_category"].values():
        for goal in goals:
            goal["position"][2] = -goal["position"][2]  # Z not flipped: a Z-up writer's mistake
    conversion = read_habitat_episodes(write(tmp_path / "val.json.gz", document), scene_dir)
    assert len(conversion.notes) == 1 and "disagree" in conversion.notes[0]


def test_plain_json_and_a_split_with_content_files(tmp_path, scene_dir, scene):
    plain = write(tmp_path / "one.json", objectnav_document(scene, STARTS[:1]), zipped=False)
    assert [e.id for e in read_habitat_episodes(plain, scene_dir).episode_set.episodes] == ["0"]
    split = tmp_path / "val"
    (split / "content").mkdir(parents=True)
    write(split / "val.json.gz", {"episodes": [], "category_to_task_category_id": {}})
    write(split / "content" / "a.json.gz", objectnav_document(scene, STARTS[:2]))
    write(split / "content" / "b.json.gz", objectnav_document(scene, STARTS[2:3]))
    ids = [e.id for e in read_habitat_episodes(split / "val.json.gz", scene_dir).episode_set.episodes]
    assert ids == ["0", "1", "2"]
    # Ids repeat across content files (one per scene, each counting from 0): they get the
    # scene's stem. The same id twice in one scene is refused, not renumbered.
    shutil.copy(bundled_dir() / "studio_plus.json", scene_dir / "studio_plus.json")
    studio = objectnav_document(load_named("studio_plus"), [("0", 3.0, 2.5, 0.0, "bed")],
                                scene_id="hm3d/val/00002-studio/studio_plus.basis.glb")
    write(split / "content" / "b.json.gz", studio)
    conversion = read_habitat_episodes(split / "val.json.gz", scene_dir)
    assert [e.id for e in conversion.episode_set.episodes] == ["compact_flat_0", "compact_flat_1", "studio_plus_0"]
    assert conversion.notes == []
    write(split / "content" / "b.json.gz", objectnav_document(scene, STARTS[:1]))
    with pytest.raises(UserError, match="repeats within one scene"):
        read_habitat_episodes(split / "val.json.gz", scene_dir)


def camera_rotation(yaw: float, down_deg: float) -> list[float]:
    """A heading (as habitat_rotation) then a tilt about the camera's own X axis (down: negative)."""
    _, hy, _, hw = habitat_rotation(yaw)
    half = math.radians(-down_deg) / 2
    ax, aw = math.sin(half), math.cos(half)
    return [hw * ax, hy * aw, -hy * ax, hw * aw]


def image_camera(x, y, yaw, height=1.2, down=20.0) -> dict:
    return {"position": habitat_position(x, y, height), "rotation": camera_rotation(yaw, down), "hfov": 90,
            "image_dimensions": [96, 128], "frame_coverage": 0.2, "object_coverage": 0.9}


def goat_document(scene) -> dict:
    sofa, chair_2 = scene.object("sofa_1"), scene.object("chair_2")
    goals = {
        f"{SCENE_FILE}_sofa": [{**object_goal(sofa, 5), "lang_desc": "the grey sofa facing the TV",
                                "children_object_categories": []}],
        f"{SCENE_FILE}_chair": [{**object_goal(scene.object("chair_1"), 76), "lang_desc": "a chair"},
                                {**object_goal(chair_2, 77), "lang_desc": "the right-hand kitchen chair",
                                 # toward the chair from the kitchen's east side, then facing the wall
                                "image_goals": [image_camera(7.6, 2.5, math.pi), image_camera(7.6, 2.5, 0.0)]}],
        f"{SCENE_FILE}_bed": [object_goal(scene.object("bed_1"), 9)],
    }
    tasks = [["bed", "object", 9], ["chair", "description", 77], ["chair", "image", 77, 0],
             ["spaceship", "object", 1], ["chair", "image", 77, 1], ["sofa", "description", 5]]
    episode = {"episode_id": "0", "scene_id": SCENE_ID, "start_position": habitat_position(3.5, 3.0),
               "start_rotation": habitat_rotation(0.0), "tasks": tasks, "goals": [], "object_category": None}
    return {"episodes": [episode], "goals": goals}


def test_goat_bench_subtasks(tmp_path, scene_dir, scene):
    conversion = read_habitat_episodes(write(tmp_path / "goat.json.gz", goat_document(scene)), scene_dir)
    assert conversion.task == "goat"
    (episode,) = conversion.episode_set.episodes
    kinds = [(g.kind, g.category, g.instance_id, g.text) for g in episode.goals]
    assert kinds == [("object", "bed", None, ""),
                     ("description", "chair", "chair_2", "the right-hand kitchen chair"),
                     ("image", "chair", "chair_2", ""),
                     ("description", "sofa", "sofa_1", "the grey sofa facing the TV")]
    image = episode.goals[2]
    assert (image.view.x, image.view.y) == pytest.approx((7.6, 2.5))
    assert abs(abs(image.view.yaw_deg) - 180.0) < 1e-6
    assert image.mask_fraction > 0.02
    with Image.open(io.BytesIO(conversion.images[image.image])) as decoded:
        assert decoded.size == (128, 96)
    # The view facing the wall shows no chair: left out, said; so is the unknown category.
    assert any("does not show" in note for note in conversion.notes)
    assert any("spaceship" in note for note in conversion.notes)
    assert (episode.start.x, episode.start.y) == pytest.approx((3.5, 3.0))
    assert episode.start.yaw == pytest.approx(0.0, abs=1e-9)


def _bad(tmp_path, scene_dir, document, zipped=True) -> str:
    with pytest.raises(UserError) as caught:
        read_habitat_episodes(write(tmp_path / "bad.json.gz", document, zipped), scene_dir)
    message = str(caught.value)
    assert "\n" not in message
    return message


def test_bad_files_give_one_line_each(tmp_path, scene_dir, scene):
    good = objectnav_document(scene, STARTS[:1])

    def changed(**fields):
        document = json.loads(json.dumps(good))
        document["episodes"][0].update(fields)
        return document

    assert "start_rotation" in _bad(tmp_path, scene_dir, changed(start_rotation=[0, 0, 0, 0]))
    assert "expected 3 numbers" in _bad(tmp_path, scene_dir, changed(start_position=[1, 2]))
    assert "finite" in _bad(tmp_path, scene_dir, changed(start_position=[1, 2, float("nan")]))
    assert "not found under" in _bad(tmp_path, scene_dir, changed(scene_id="hm3d/val/x/nowhere.basis.glb"))
    assert "'..'" in _bad(tmp_path, scene_dir, changed(scene_id="../../etc/passwd"))
    assert "no category of scene" in _bad(tmp_path, scene_dir, changed(object_category="spaceship"))
    assert "episode_id" in _bad(tmp_path, scene_dir, changed(episode_id=None))
    assert "not a habitat episode file" in _bad(tmp_path, scene_dir, {"format": "vlmnav-episodes"})
    assert "ObjectNav" in _bad(tmp_path, scene_dir, {"episodes": [{"id": 1}]})
    (tmp_path / "junk.json.gz").write_bytes(b"\x1f\x8b" + b"not gzip at all")
    with pytest.raises(UserError, match="damaged gzip"):
        read_habitat_episodes(tmp_path / "junk.json.gz", scene_dir)
    (tmp_path / "text.json").write_text("{nope")
    with pytest.raises(UserError, match="not valid JSON"):
        read_habitat_episodes(tmp_path / "text.json", scene_dir)
    with pytest.raises(UserError, match="file not found"):
        read_habitat_episodes(tmp_path / "missing.json.gz", scene_dir)
    with pytest.raises(UserError, match="not a folder"):
        read_habitat_episodes(tmp_path / "text.json", tmp_path / "nowhere")


def test_a_gzip_bomb_stops_at_the_limit(tmp_path, scene_dir, monkeypatch):
    monkeypatch.setattr(habitat_files, "MAX_JSON_BYTES", 100_000)
    path = tmp_path / "bomb.json.gz"
    path.write_bytes(gzip.compress(b'{"episodes": [' + b" " * 5_000_000 + b"]}"))
    assert path.stat().st_size < 100_000
    with pytest.raises(UserError, match="MB of JSON"):
        read_habitat_episodes(path, scene_dir)


def test_eval_runs_a_habitat_file_and_reports_a_start_in_an_obstacle(tmp_path, scene_dir, scene, capsys):
    """The converted set runs in the resumable eval; the start inside the sofa is not moved: its
    episode fails with that reason in episodes.jsonl and summary.json."""
    starts = [STARTS[0], STARTS[3]]
    path = write(tmp_path / "val.json.gz", objectnav_document(scene, starts))
    out = tmp_path / "run"
    command = ["eval", "--episode-file", str(path), "--scene-dir", str(scene_dir), "--method", "vlmnav",
               "--vlm", "oracle", "--max-steps", "2", "--no-replay-images", "--quiet", "--out", str(out)]
    assert main(command) == 0
    converted = load_episode_set(out / "habitat_episodes.json")
    assert [(e.id, round(e.start.x, 4), round(e.start.y, 4)) for e in converted.episodes] == [
        ("0", 3.5, 3.0), ("3", 2.3, 0.52)]
    records = {r["episode_id"]: r for r in map(json.loads, (out / "episodes.jsonl").read_text().splitlines())}
    assert records["0"]["status"] == "ok" and records["0"]["steps"] >= 1
    assert records["3"]["status"] == "error"
    assert "inside an obstacle or off the floor" in records["3"]["error"]
    assert "(2.30, 0.52)" in records["3"]["error"]
    summary = json.loads((out / "summary.json").read_text())
    assert [f["episode_id"] for f in summary["failed_episodes"]] == ["3"]
    # The same command again resumes the same run (the conversion is the same file).
    assert main(command) == 0
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 2


def test_eval_flags_give_one_line_errors(tmp_path, scene_dir, scene, capsys):
    base = ["eval", "--method", "vlmnav", "--vlm", "oracle", "--out", str(tmp_path / "run")]
    assert main([*base, "--scene-dir", str(scene_dir)]) == 2
    assert "only with --episode-file" in capsys.readouterr().err
    path = write(tmp_path / "val.json.gz", objectnav_document(scene, STARTS[:1]))
    assert main([*base, "--episode-file", str(path)]) == 2
    assert "needs --scene-dir" in capsys.readouterr().err
    assert main([*base, "--episode-file", str(path), "--scene-dir", str(tmp_path / "none")]) == 2
    error = capsys.readouterr().err
    assert "not a folder" in error and "Traceback" not in error


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    """compact_flat exported in the HM3D layout: DIR/compact_flat/compact_flat.glb + siblings."""
    folder = tmp_path_factory.mktemp("exported")
    export_scene(load_named("compact_flat"), folder, "compact_flat")
    return folder


def test_a_habitat_file_over_an_exported_home(tmp_path, exported, scene):
    """The file's starts and goals land where it says on the home read back from the export
    (found as DIR/STEM/STEM.glb for the scene id's .basis.glb), and eval runs it."""
    starts = STARTS[:2]
    path = write(tmp_path / "val.json.gz", objectnav_document(scene, starts))
    conversion = read_habitat_episodes(path, exported)
    home_path = (exported / "compact_flat" / "compact_flat.glb").resolve()
    home = load_named(home_path)
    assert home.mesh is not None  # the mesh home, not the JSON apartment
    for episode, (eid, x, y, yaw, _) in zip(conversion.episode_set.episodes, starts):
        assert Path(episode.scene) == home_path
        assert (episode.id, episode.start.x, episode.start.y) == pytest.approx((eid, x, y), abs=1e-9)
        assert math.cos(episode.start.yaw - yaw) == pytest.approx(1.0)
    for subtasks in conversion.file_goals.values():
        for goal in subtasks[0]:
            nearest = min(math.dist(o.position, goal.position[:2]) for o in home.objects if o.category == goal.category)
            assert nearest < 0.05
    assert conversion.notes == []
    out = tmp_path / "run"
    assert main(["eval", "--episode-file", str(path), "--scene-dir", str(exported), "--method", "vlmnav", "--vlm",
                 "oracle", "--max-steps", "2", "--no-replay-images", "--quiet", "--out", str(out)]) == 0
    records = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert [(r["episode_id"], r["status"], r["scene"]) for r in records] == [
        ("0", "ok", str(home_path)), ("1", "ok", str(home_path))]


def test_a_goat_file_with_nothing_to_run_is_one_line(tmp_path, scene_dir, scene):
    document = goat_document(scene)
    document["episodes"][0]["tasks"] = [["spaceship", "object", 1], ["rocket", "object", 2]]
    message = _bad(tmp_path, scene_dir, document)
    assert "no episode can run here" in message and "2 GOAT subtasks whose category the home lacks" in message


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
FIELDS = ("episode_id", "scene_id", "start_position", "start_rotation", "object_category", "tasks", "info",
          "a task", "a task's object id", "a goal's position", "a goal's lang_desc", "the goal table")


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(["objectnav", "goat"]), field=st.sampled_from(FIELDS), value=JSON_VALUES)
def test_any_value_in_any_field_is_read_or_refused_in_one_line(tmp_path, scene_dir, scene, kind, field, value):
    document = objectnav_document(scene, STARTS[:1]) if kind == "objectnav" else goat_document(scene)
    episode = document["episodes"][0]
    if kind == "goat":  # image goals build a simulator: kept out of the 80 examples (tested above)
        episode["tasks"] = [task for task in episode["tasks"] if task[1] != "image"]
    table = document["goals" if kind == "goat" else "goals_by_category"]
    first_goal = next(iter(table.values()))[-1]
    if field == "a task":
        episode.setdefault("tasks", [[]])[0] = value
    elif field == "a task's object id":
        episode.setdefault("tasks", [["chair", "description", 0]])[-1][2] = value
    elif field == "a goal's position":
        first_goal["position"] = value
    elif field == "a goal's lang_desc":
        first_goal["lang_desc"] = value
    elif field == "the goal table":
        document["goals" if kind == "goat" else "goals_by_category"] = value
    else:
        episode[field] = value
    path = write(tmp_path / "fuzz.json", document, zipped=False)
    try:
        read_habitat_episodes(path, scene_dir, load_scene=lambda _: scene)
    except UserError as error:
        assert "\n" not in str(error)


def test_episodes_validate_reads_habitat_files_and_names_each_bad_start(tmp_path, scene_dir, scene, capsys):
    path = write(tmp_path / "val.json.gz", objectnav_document(scene, [STARTS[0], STARTS[3]]))
    assert main(["episodes", "validate", str(path), "--scene-dir", str(scene_dir), "--deep"]) == 0
    out = capsys.readouterr().out
    assert f"{path}: ok (2 objectnav episodes, habitat layout)" in out
    notes = [line for line in out.splitlines() if "note:" in line]
    assert len(notes) == 1 and "3: start (2.30, 0.52) is inside an obstacle or off the floor" in notes[0]
    assert main(["episodes", "validate", str(tmp_path / "none.json.gz"), "--scene-dir", str(scene_dir)]) == 2
    assert "file not found" in capsys.readouterr().err


def test_scene_ids_are_found_under_the_scene_folder(tmp_path):
    scene_id = "data/scene_datasets/hm3d/val/00800-TEEsavR23oF/TEEsavR23oF.basis.glb"
    home = tmp_path / "hm3d" / "val" / "00800-TEEsavR23oF"
    home.mkdir(parents=True)
    (home / "TEEsavR23oF.basis.glb").write_bytes(b"")
    assert habitat_files.find_scene(scene_id, tmp_path) == (home / "TEEsavR23oF.basis.glb").resolve()
    (home / "TEEsavR23oF.glb").write_bytes(b"")  # HM3D's glb download: preferred (no Basis textures)
    assert habitat_files.find_scene(scene_id, tmp_path) == (home / "TEEsavR23oF.glb").resolve()
    # DIR may be any folder above the scene's: the id's leading folders are dropped in turn.
    assert habitat_files.find_scene(scene_id, tmp_path / "hm3d" / "val") == (home / "TEEsavR23oF.glb").resolve()
    exported = tmp_path / "exports" / "TEEsavR23oF"
    exported.mkdir(parents=True)
    (exported / "TEEsavR23oF.glb").write_bytes(b"")
    assert habitat_files.find_scene(scene_id, tmp_path / "exports") == (exported / "TEEsavR23oF.glb").resolve()
    assert habitat_files.find_scene("hm3d/val/x/other.basis.glb", tmp_path) is None
    assert habitat_files.scene_stem("a/b/c.basis.glb") == "c" and habitat_files.scene_stem("c.glb") == "c"
    for bad in ("/etc/passwd", "hm3d/../../x.glb", ""):
        with pytest.raises(ValueError):
            habitat_files.find_scene(bad, tmp_path)
