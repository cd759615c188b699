import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.runner.goals import category_of, resolve_goal
from vlmnav_app.scenes import catalog


@pytest.fixture(scope="module")
def scene():
    return catalog.load_named("compact_flat")


@pytest.mark.parametrize("text, category", [("sofa", "sofa"), ("TVs", "tv"), ("coffee table", "coffee_table"),
                                            ("Floor Lamp", "lamp"), ("plants", "plant"), ("washing machine", "washing_machine")])
def test_category_names_plurals_and_nouns(text, category):
    assert category_of(text) == category


def test_a_category_is_an_object_goal(scene):
    goal = resolve_goal(scene, "  Sofa ")
    assert (goal.kind, goal.category, goal.instance_id) == ("object", "sofa", None)


def test_a_description_aims_at_the_best_matching_instance(scene):
    assert resolve_goal(scene, "the plant in a blue pot").instance_id == "plant_2"
    # Both chairs are "next to the brown table"; the colour decides.
    assert resolve_goal(scene, "the blue chair by the table").instance_id == "chair_2"
    # The armchair's description mentions the grey sofa; the category word wins.
    goal = resolve_goal(scene, "the grey sofa")
    assert (goal.kind, goal.instance_id, goal.text) == ("description", "sofa_1", "the grey sofa")


def test_category_missing_from_the_scene_is_a_one_line_error(scene):
    with pytest.raises(UserError, match="has no desk; it has: .*sofa"):
        resolve_goal(scene, "desk")


@pytest.mark.parametrize("text", ["", "   ", "a spaceship"])
def test_nothing_to_aim_at(scene, text):
    with pytest.raises(UserError):
        resolve_goal(scene, text)
