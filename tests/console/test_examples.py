"""The bundled example goal images stay in sync with the bundled scenes."""

from vlmnav_app.console.goals import example_goals
from vlmnav_app.scenes.catalog import list_scenes, load_named


def test_every_example_names_a_real_object_of_a_bundled_scene():
    examples = example_goals()
    assert len(examples) >= 5
    for example in examples:
        assert example.scene in list_scenes(), example.name
        scene = load_named(example.scene)
        obj = scene.object(example.instance_id)  # KeyError if the scene changed under the image
        assert obj.category == example.category
        goal = example.load()
        assert goal.kind == "image" and goal.image.shape[2] == 3 and goal.instance_id == obj.id
        assert example.path.stat().st_size < 50_000, "example images stay small"
