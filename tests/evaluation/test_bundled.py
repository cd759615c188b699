"""The bundled episode sets and sweep files: valid, matching today's scenes, and runnable (GOAT:
subtasks follow each other without a reset)."""

import glob
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.evaluation.episode_io import episode_set_to_json, load_episode_set
from vlmnav_app.evaluation.episode_set import ViewPose
from vlmnav_app.evaluation.generate import OBJECTNAV, _footprint_distance, check_against_scenes
from vlmnav_app.evaluation.runner import bundled_episodes_dir, evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation.store import read_lines
from vlmnav_app.evaluation.sweep import load_sweep
from vlmnav_app.scenes import catalog
from vlmnav_app.types import Pose2D

EPISODES = bundled_episodes_dir()


def test_objectnav_v1_covers_every_scene_and_category():
    episode_set = load_episode_set(EPISODES / "objectnav_v1.json")
    assert episode_set.task == "objectnav" and len(episode_set.episodes) >= 40
    assert {e.scene for e in episode_set.episodes} == set(catalog.list_scenes())
    assert {e.goals[0].category for e in episode_set.episodes} == set(OBJECTNAV)
    assert all(e.start_geodesic_m >= 2.0 for e in episode_set.episodes)
    first = [e.scene for e in episode_set.episodes[: len(catalog.list_scenes())]]
    assert len(set(first)) == len(first), "the first episodes should cover every scene (interleaved)"


def test_goat_v1_has_5_to_10_subtasks_of_every_modality_with_stored_images():
    episode_set = load_episode_set(EPISODES / "goat_v1.json")
    assert episode_set.task == "goat" and len(episode_set.episodes) >= 3
    for episode in episode_set.episodes:
        scene = catalog.load_named(episode.scene)
        assert 5 <= len(episode.goals) <= 10
        assert {g.kind for g in episode.goals} == {"object", "description", "image"}
        for previous, goal in zip(episode.goals, episode.goals[1:]):
            assert previous.category != goal.category
        for goal in episode.goals:
            if goal.kind == "image":
                assert goal.image_rgb.ndim == 3 and goal.mask_fraction >= 0.08
                distance = _footprint_distance(scene.object(goal.instance_id), goal.view.x, goal.view.y)
                assert 0.5 <= distance <= 2.0
            if goal.kind == "description":
                assert goal.text == scene.object(goal.instance_id).description


@pytest.mark.parametrize("name", ["objectnav_v1.json", "goat_v1.json"])
def test_bundled_sets_match_the_scenes_they_were_made_from(name):
    episode_set = load_episode_set(EPISODES / name, load_images=False)
    notes = check_against_scenes(episode_set)
    assert notes == [], f"regenerate {name} as a new version: {notes}"


def test_bundled_sweep_files_parse():
    files = sorted(glob.glob(str(Path(__file__).parents[2] / "vlmnav_app" / "evaluation" / "sweeps" / "*.toml")))
    assert files
    for path in files:
        assert load_sweep(path).runs


@pytest.mark.slow
def test_a_goat_episode_runs_its_subtasks_in_a_row(tmp_path):
    settings = EvalSettings.of(task="goat", method="vlmnav", vlm="oracle", episodes=1, width=128, height=72, max_steps=3)
    summary = evaluate(settings, tmp_path, progress=False, print_table=False).summary
    episode = load_episode_set(EPISODES / "goat_v1.json", load_images=False).episodes[0]
    record = read_lines(tmp_path / "episodes.jsonl")[0]
    assert record["status"] == "ok", record.get("traceback")
    assert [s["goal_kind"] for s in record["subtasks"]] == [g.kind for g in episode.goals]
    counts = Counter(g.kind for g in episode.goals)
    assert summary["subtasks"] == len(episode.goals)
    assert {k: summary[f"subtasks_{k}"] for k in counts} == dict(counts)
    assert all(summary[f"sr_{k}"] is not None for k in counts)
    steps = read_lines(tmp_path / "steps.jsonl")
    for k in range(1, len(episode.goals)):
        first_step = next(s for s in steps if s["event"]["subtask"] == k)
        assert first_step["record"]["pose"] == pytest.approx(record["subtasks"][k - 1]["final_pose"], abs=1e-3)


@pytest.mark.parametrize("path", sorted(EPISODES.glob("*.json")), ids=lambda p: p.name)
def test_every_bundled_file_loads_to_what_it_says(path):
    """What the reader before the schema (msgspec, file_schema) loaded, field for field: written
    back the set is the file; the images are the JPEGs' pixels; yaws in radians, views in degrees
    through radians as before, numbers floats, absent keys None or ""."""
    data = json.loads(path.read_text(encoding="utf-8"))
    episode_set = load_episode_set(path)
    assert episode_set_to_json(episode_set) == data
    assert episode_set.name == data["name"] and episode_set.generator == data["generator"]
    for episode, raw in zip(episode_set.episodes, data["episodes"]):
        assert episode.start == Pose2D(raw["start"]["x"], raw["start"]["y"], math.radians(raw["start"]["yaw_deg"]))
        assert type(episode.start_geodesic_m) is float
        for goal, raw_goal in zip(episode.goals, raw["goals"]):
            assert goal.instance_id == raw_goal.get("instance_id") and goal.text == raw_goal.get("text", "")
            assert goal.image == raw_goal.get("image") and goal.mask_fraction == raw_goal.get("mask_fraction")
            if goal.kind == "image":
                view = raw_goal["view"]
                assert goal.view == ViewPose(view["x"], view["y"], math.degrees(math.radians(view["yaw_deg"])))
                with Image.open(path.parent / goal.image) as image:
                    assert np.array_equal(goal.image_rgb, np.asarray(image.convert("RGB")))
            else:
                assert goal.view is None and goal.image_rgb is None
