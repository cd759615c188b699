"""Episode files: a valid file round-trips; each kind of mistake gives one line naming the field."""

import json
import math

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.evaluation.episode_io import EpisodeFileError, load_episode_set, save_episode_set


def goat_data() -> dict:
    return {
        "format": "vlmnav-episodes",
        "version": 1,
        "name": "tiny",
        "task": "goat",
        "episodes": [
            {
                "id": "ep0",
                "scene": "flat",
                "start": {"x": 1.0, "y": 2.0, "yaw_deg": 90},
                "goals": [
                    {"kind": "object", "category": "sofa"},
                    {"kind": "description", "category": "bed", "instance_id": "bed_1", "text": "the blue bed"},
                    {"kind": "image", "category": "tv", "instance_id": "tv_1", "image": "img/ep0_2.jpg",
                     "view": {"x": 3.0, "y": 1.0, "yaw_deg": 0.0}, "mask_fraction": 0.2},
                ],
            }
        ],
    }


def write(tmp_path, data, image=True):
    if image:
        (tmp_path / "img").mkdir(exist_ok=True)
        Image.fromarray(np.full((24, 32, 3), 120, np.uint8)).save(tmp_path / "img" / "ep0_2.jpg")
    path = tmp_path / "set.json"
    path.write_text(json.dumps(data))
    return path


def test_a_valid_file_loads_and_round_trips(tmp_path):
    episode_set = load_episode_set(write(tmp_path, goat_data()))
    episode = episode_set.episodes[0]
    assert episode_set.task == "goat" and episode.start.yaw == pytest.approx(math.pi / 2)
    assert [g.kind for g in episode.goals] == ["object", "description", "image"]
    image_goal = episode.goals[2].to_goal()
    assert image_goal.image.shape == (24, 32, 3) and image_goal.instance_id == "tv_1"
    assert episode.goals[0].to_goal().text == "sofa"

    again = tmp_path / "copy" / "set.json"
    (tmp_path / "copy" / "img").mkdir(parents=True)
    (tmp_path / "copy" / "img" / "ep0_2.jpg").write_bytes((tmp_path / "img" / "ep0_2.jpg").read_bytes())
    save_episode_set(episode_set, again)
    assert load_episode_set(again).episodes == episode_set.episodes


def edit(data, path, value):
    """Set (or delete, for value=KeyError) the field at a dotted path such as episodes.0.start.x."""
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node[int(key)] if key.isdigit() else node[key]
    key = int(last) if last.isdigit() else last
    if value is KeyError:
        del node[key]
    else:
        node[key] = value
    return data


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("format", "scenes", "format: expected 'vlmnav-episodes'"),
        ("version", 7, "version: unsupported version 7"),
        ("task", "pointnav", "task: expected one of objectnav, goat"),
        ("episodes", [], "episodes: the list is empty"),
        ("episodes.0.start.x", "left", "episodes[0].start.x: expected a number, got 'left'"),
        ("episodes.0.start.yaw_deg", KeyError, "episodes[0].start.yaw_deg: missing"),
        ("episodes.0.scene", 3, "episodes[0].scene: expected a string, got 3"),
        ("episodes.0.goals.0.kind", "smell", "episodes[0].goals[0].kind: expected one of object, description, image"),
        ("episodes.0.goals.1.text", " ", "episodes[0].goals[1].text: a description goal needs a non-empty text"),
        ("episodes.0.goals.1.instance_id", KeyError, "episodes[0].goals[1].instance_id: missing"),
        ("episodes.0.goals.2.image", "img/none.jpg", "episodes[0].goals[2].image: file not found (img/none.jpg)"),
        ("episodes.0.goals.2.image", "../x.jpg", "episodes[0].goals[2].image: must be a path inside"),
        ("episodes.0.goals", [], "episodes[0].goals: a goat episode has 1-10 goals, got 0"),
        ("episodes.0.start.x", float("nan"), "episodes[0].start.x: expected a finite number"),
        ("episodes.0.goals.2.view.yaw_deg", float("inf"), "episodes[0].goals[2].view.yaw_deg: expected a finite number"),
        ("episodes.0.start.x", 10**400, "episodes[0].start.x: expected a finite number, got 1000"),  # no float
        ("episodes.0.start.y", False, "episodes[0].start.y: expected a number, got False"),
        ("version", True, "version: expected an integer, got True"),
        ("version", 1.0, "version: expected an integer, got 1.0"),
        ("task", 3, "task: expected a string, got 3"),
        ("episodes.0.id", "", "episodes[0].id: must not be empty"),
        ("episodes.0.goals.0.category", "", "episodes[0].goals[0].category: must not be empty"),
        ("episodes.0.start", [1, 2, 3], "episodes[0].start: expected an object with x, y, yaw_deg, got [1, 2, 3]"),
        ("episodes.0.goals.1", "bed", "episodes[0].goals[1]: expected an object, got 'bed'"),
        ("episodes.0.goals.1.txt", "the bed", "episodes[0].goals[1]: unknown key 'txt' (allowed: kind, category, "
                                               "instance_id, text, image, view, mask_fraction)"),
        ("episodes.0.start.z", 0, "episodes[0].start: unknown key 'z' (allowed: x, y, yaw_deg)"),
        ("scenes", {"flat": {"digest": 3}}, "scenes.flat: expected an object with a string 'digest'"),
    ],
)
def test_each_mistake_names_the_file_and_field(tmp_path, field, value, message):
    path = write(tmp_path, edit(goat_data(), field, value))
    with pytest.raises(EpisodeFileError) as error:
        load_episode_set(path)
    assert str(error.value).startswith(f"{path}: ")
    assert message in str(error.value)
    assert "\n" not in str(error.value)


def test_an_integer_is_a_number_and_absent_keys_are_none(tmp_path):
    data = edit(edit(goat_data(), "episodes.0.start.x", 1), "episodes.0.goals.2.mask_fraction", 0)
    episode = load_episode_set(write(tmp_path, data)).episodes[0]
    assert type(episode.start.x) is float and type(episode.goals[2].mask_fraction) is float
    assert episode.start_geodesic_m is None and episode.goals[0].instance_id is None and episode.goals[0].text == ""


def test_objectnav_episodes_have_exactly_one_object_goal(tmp_path):
    data = edit(goat_data(), "task", "objectnav")
    with pytest.raises(EpisodeFileError, match=r"episodes\[0\]\.goals: an objectnav episode has exactly 1 goal, got 3"):
        load_episode_set(write(tmp_path, data))
    data["episodes"][0]["goals"] = [data["episodes"][0]["goals"][1]]
    with pytest.raises(EpisodeFileError, match=r"goals\[0\]\.kind: objectnav goals are 'object'"):
        load_episode_set(write(tmp_path, data))


def test_duplicate_ids_bad_json_and_a_missing_file(tmp_path):
    data = goat_data()
    data["episodes"].append(dict(data["episodes"][0]))
    with pytest.raises(EpisodeFileError, match=r"episodes\[1\]\.id: duplicate id 'ep0'"):
        load_episode_set(write(tmp_path, data))
    bad = tmp_path / "bad.json"
    bad.write_text("{\"format\": ")
    with pytest.raises(EpisodeFileError, match="bad.json: not valid JSON"):
        load_episode_set(bad)
    with pytest.raises(EpisodeFileError, match="nothing.json: file not found"):
        load_episode_set(tmp_path / "nothing.json")


def test_a_corrupt_image_is_reported_not_raised(tmp_path):
    path = write(tmp_path, goat_data())
    (tmp_path / "img" / "ep0_2.jpg").write_bytes(b"not a jpeg")
    with pytest.raises(EpisodeFileError, match=r"goals\[2\]\.image: not a readable image"):
        load_episode_set(path)


def test_a_later_version_is_named_before_its_new_keys(tmp_path):
    data = goat_data()
    data["version"] += 1
    data["episodes"][0]["lighting"] = "dusk"  # a key a later version might add
    with pytest.raises(EpisodeFileError, match="version: unsupported version"):
        load_episode_set(write(tmp_path, data))
