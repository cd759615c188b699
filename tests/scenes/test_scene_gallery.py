"""Gallery renders (the real simulator camera) and plans; descriptions from neighbours."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.scenes.catalog import scene_path
from vlmnav_app.scenes.categories import CATEGORIES
from vlmnav_app.scenes.describe import describe, object_name
from vlmnav_app.scenes.gallery import render_category_observation, write_gallery
from vlmnav_app.scenes.loader import load_scene

from .helpers import mutated, two_rooms


@pytest.mark.parametrize("name", list(CATEGORIES))
def test_each_category_is_well_in_view(name):
    observation = render_category_observation(name)
    body = next(b for b, owner in observation.instance_names.items() if owner == f"{name}_1")
    mask = observation.instance_mask == body
    height, width = mask.shape
    assert mask.mean() > 0.02, "the object covers a fair part of the picture"
    rows, cols = np.nonzero(mask)
    assert rows.min() > 2 and rows.max() < height - 3 and cols.min() > 2 and cols.max() < width - 3, "not cut off"
    depth = observation.depth[mask]
    assert 1.0 < float(np.median(depth)) < 4.5


def test_the_scene_view_stands_on_reachable_floor_and_sees_the_first_rooms_furniture():
    from vlmnav_app.scenes.catalog import load_named
    from vlmnav_app.scenes.gallery import scene_view_pose
    from vlmnav_app.scenes.parts import scene_parts
    from vlmnav_app.scenes.reachability import free_space
    from vlmnav_app.sim import CameraConfig, PybulletWorld

    scene = load_named("compact_flat")
    pose = scene_view_pose(scene)
    space = free_space(scene)
    assert space.reachable[space.grid.cell_of(pose.x, pose.y)]
    world = PybulletWorld(scene_parts(scene), camera=CameraConfig(width=320, height=180))
    try:
        observation = world.render(pose)
    finally:
        world.close()
    seen = {observation.instance_names[b] for b in set(observation.instance_mask.ravel().tolist()) if b >= 0}
    first_object = next(o.id for o in scene.objects if o.room == scene.rooms[0].id)
    assert first_object in seen


def test_write_gallery_plans_only(tmp_path):
    written = write_gallery(tmp_path, [scene_path("studio_plus")], plans_only=True)
    assert [p.name for p in written] == ["plan_studio_plus.png"]
    image = Image.open(written[0])
    assert image.size[0] > 300 and image.size[1] > 300


def test_description_names_colour_room_and_the_nearest_neighbours():
    scene = load_scene(two_rooms())
    chair = scene.object("chair_1")
    text = describe(chair, scene.objects, scene.rooms)
    assert text.startswith("A red chair") and "living room" in text
    assert "blue" not in text  # the bed is in the other room
    sofa = describe(scene.object("sofa_1"), scene.objects, scene.rooms)
    assert sofa.startswith("A grey three-seat sofa against a wall of the living room")


def test_twins_in_one_room_get_a_size_word():
    def add_plants(data):
        for i, (height, x) in enumerate(((1.6, 0.35), (0.6, 3.6))):
            data["objects"].append({"id": f"plant_{i + 1}", "category": "plant", "room": "living",
                                    "position": [x, 2.6], "yaw_deg": 0, "size": [0.45, 0.45, height],
                                    "color": [190, 100, 60], "description": "x"})
        data["objects"].pop(2)  # the chair stood where the second plant goes

    scene = load_scene(mutated(add_plants))
    names = {o.id: object_name(o, scene.objects) for o in scene.objects}
    assert names["plant_1"] == "tall plant in a terracotta pot"
    assert names["plant_2"] == "short plant in a terracotta pot"
    assert object_name(scene.object("sofa_1"), scene.objects) == "grey three-seat sofa"
