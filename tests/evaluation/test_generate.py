"""Episode generation: deterministic, starts navigable and far enough, scene files referenced
relative to the episode file."""

import math
import shutil

import pytest

from vlmnav_app.evaluation.episode_io import load_episode_set
from vlmnav_app.evaluation.generate import GenerateSettings, check_against_scenes, generate_to_file
from vlmnav_app.scenes import catalog

pytestmark = pytest.mark.slow


def test_the_same_arguments_give_the_same_file_and_valid_episodes(tmp_path):
    settings = GenerateSettings(task="objectnav", per_scene=3, seed=11, min_geodesic_m=2.5, scenes=("studio_plus",))
    first, second = tmp_path / "a" / "set.json", tmp_path / "b" / "set.json"
    generate_to_file(settings, first)
    generate_to_file(settings, second)
    assert first.read_bytes() == second.read_bytes()

    episode_set = load_episode_set(first)
    assert len(episode_set.episodes) == 3 and episode_set.name == "set"
    assert all(e.start_geodesic_m >= 2.5 and math.isfinite(e.start_geodesic_m) for e in episode_set.episodes)
    notes = check_against_scenes(episode_set, deep=True)  # starts navigable, goals reachable, same l
    assert notes == []


def test_a_scene_file_is_referenced_relative_to_the_episode_file(tmp_path):
    scene_file = tmp_path / "scenes" / "mine.json"
    scene_file.parent.mkdir()
    shutil.copy(catalog.scene_path("studio_plus"), scene_file)
    out = tmp_path / "sets" / "mine_v1.json"
    generate_to_file(GenerateSettings(task="objectnav", per_scene=1, scenes=(str(scene_file),)), out)
    episode_set = load_episode_set(out)
    assert episode_set.episodes[0].scene == "../scenes/mine.json"
    assert check_against_scenes(episode_set) == []
