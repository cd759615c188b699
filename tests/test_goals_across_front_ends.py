"""One goal resolver under every front end: the console (a real ConsoleApp on a real viser
server), `vlmnav-app episode` (its CLI, end to end) and `eval` (an episode file of typed goals,
read as `eval` reads it) resolve the same typed goals to the same object in every bundled scene."""

from __future__ import annotations

import json

import pytest

from vlmnav_app.cli import main
from vlmnav_app.scenes import catalog
from vlmnav_app.scenes.colors import color_name

TIMEOUT = 60
SCENES = catalog.list_scenes()
# Categories, their everyday synonyms and plurals, and descriptions (colour, room, neighbours).
TYPED = (
    "couch", "sofa", "television", "TV", "refrigerator", "fridge", "houseplant", "plants", "bookcase",
    "the bed in the bedroom", "the red armchair", "the blue chair by the table", "the plant in a blue pot",
    "the grey sofa", "the fridge in the kitchen", "the black TV in the living room",
)
NAMED = ("couch", "television", "the bed in the bedroom", "the red armchair")  # run through `episode` too
NONSENSE = "the purple elephant on the moon"


def ground_truth(goal) -> tuple:
    return (goal.kind, goal.category, goal.instance_id)


@pytest.fixture(scope="module")
def console_goals():
    """scene -> typed text -> (kind, category, instance_id) as the console's Set goal leaves it,
    or None when it located nothing."""
    from vlmnav_app.console.app import ConsoleApp
    from vlmnav_app.web.server_pieces import quiet_server
    from vlmnav_app.web.serve_settings import console_settings

    results = {}
    for name in SCENES:
        app = ConsoleApp(console_settings(port=0, vlm="oracle", mode="auto", seed=5, scene=name),
                         server=quiet_server("127.0.0.1", 0))
        try:
            results[name] = {}
            for text in (*TYPED, NONSENSE):
                assert app.set_goal_text(text).result(timeout=TIMEOUT) is True
                goal = app.session.goal
                located = goal.category is not None
                results[name][text] = ground_truth(goal) if located else None
        finally:
            app.close()
    return results


def eval_goals(tmp_path, name: str) -> dict:
    """The same texts as `typed` goals of a GOAT episode file, read by the loader `eval` uses."""
    from vlmnav_app.evaluation.episode_io import EpisodeFileError, load_episode_set

    results = {}
    for index, text in enumerate((*TYPED, NONSENSE)):
        path = tmp_path / f"{name}_{index}.json"
        path.write_text(json.dumps({
            "format": "vlmnav-episodes", "version": 1, "task": "goat",
            "episodes": [{"id": "typed", "scene": name, "start": {"x": 0, "y": 0, "yaw_deg": 0},
                          "goals": [{"kind": "typed", "text": text}]}],
        }))
        try:
            spec = load_episode_set(path).episodes[0].goals[0]
        except EpisodeFileError as error:
            assert error.field == "episodes[0].goals[0].text"
            results[text] = None
        else:
            results[text] = ground_truth(spec.to_goal())
    return results


def episode_goal(tmp_path, capsys, name: str, text: str):
    """`vlmnav-app episode --goal TEXT`: the goal its record names, or None (exit 2, one line)."""
    out = tmp_path / f"run_{name}_{abs(hash(text))}"
    code = main(["episode", "--scene", name, "--goal", text, "--vlm", "random", "--max-steps", "1",
                 "--no-images", "--out", str(out)])
    err = capsys.readouterr().err
    if code == 2:
        assert len(err.strip().splitlines()) == 1 and err.startswith("error:"), err
        return None
    assert code == 0, err
    goal = json.loads((out / "run.json").read_text())["goal"]
    return (goal["kind"], goal["category"], goal["instance_id"])


@pytest.mark.parametrize("name", SCENES)
def test_console_and_eval_resolve_every_typed_goal_alike(console_goals, tmp_path, name):
    assert eval_goals(tmp_path, name) == console_goals[name]


@pytest.mark.parametrize("name", SCENES)
def test_episode_resolves_the_named_goals_as_the_console_does(console_goals, tmp_path, capsys, monkeypatch, name):
    monkeypatch.delenv("GEMINI_API_KEY", raising=False)
    monkeypatch.delenv("GOOGLE_API_KEY", raising=False)
    for text in (*NAMED, NONSENSE):
        assert episode_goal(tmp_path, capsys, name, text) == console_goals[name][text], text


@pytest.mark.parametrize("name", SCENES)
def test_the_named_goals_are_located_where_the_scene_has_them(console_goals, name):
    scene = catalog.load_named(name)
    goals = console_goals[name]
    assert goals["couch"] == ("object", "sofa", None) and goals["sofa"] == goals["couch"]
    assert goals["television"] == ("object", "tv", None) == goals["TV"]
    assert goals["refrigerator"] == ("object", "fridge", None) == goals["fridge"]
    assert goals["houseplant"] == ("object", "plant", None) == goals["plants"]
    assert goals["bookcase"] == ("object", "bookshelf", None)
    kind, category, instance = goals["the bed in the bedroom"]
    assert (kind, category) == ("description", "bed")
    assert scene.room(scene.object(instance).room).type == "bedroom"
    red_armchairs = [o.id for o in scene.objects if o.category == "armchair" and color_name(o.color) == "red"]
    if red_armchairs:
        assert goals["the red armchair"] == ("description", "armchair", red_armchairs[0])
    else:  # the scene has no red armchair: not "the teal one", not "the red chair"
        assert goals["the red armchair"] is None
    assert goals[NONSENSE] is None


def test_red_armchair_scenes_are_checked():
    """The bundled scenes hold the cases the tests above rely on."""
    with_red_armchair = [
        name for name in SCENES
        if any(o.category == "armchair" and color_name(o.color) == "red" for o in catalog.load_named(name).objects)
    ]
    assert with_red_armchair == ["compact_flat"]
