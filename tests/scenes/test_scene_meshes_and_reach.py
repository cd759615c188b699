"""Meshes for the 3D view, and the validator's reachability."""

from __future__ import annotations

import io

import numpy as np
import pytest

from vlmnav_app.errors import SceneError
from vlmnav_app.scenes.catalog import load_named
from vlmnav_app.scenes.layout import DoorRequest, build_walls
from vlmnav_app.scenes.loader import load_scene
from vlmnav_app.scenes.meshes import owner_meshes, scene_mesh, scene_mesh_glb
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.scenes.reachability import ReachabilitySettings, free_space
from vlmnav_app.scenes.validation import validate_scene

from .helpers import two_rooms


def test_one_mesh_per_owner_with_the_parts_colours_and_extent():
    scene = load_named("compact_flat")
    parts = scene_parts(scene)
    meshes = owner_meshes(parts)
    assert set(meshes) == {p.owner for p in parts}
    sofa = meshes["sofa_1"]
    colours = {tuple(c[:3]) for c in sofa.visual.vertex_colors}
    expected = {tuple(round(v * 255) for v in p.color) for p in parts if p.owner == "sofa_1"}
    assert colours == expected
    obj = scene.object("sofa_1")
    lo, hi = sofa.bounds
    assert hi[2] == pytest.approx(obj.size[2]) and lo[2] == pytest.approx(0.0)
    assert hi[0] - lo[0] == pytest.approx(obj.size[0], abs=1e-6)  # yaw 0: width along x


def test_scene_mesh_and_glb():
    import trimesh

    scene = load_named("studio_plus")
    mesh = scene_mesh(scene)
    assert len(mesh.faces) > 1000
    glb = scene_mesh_glb(scene)
    assert glb[:4] == b"glTF"
    loaded = trimesh.load(io.BytesIO(glb), file_type="glb")
    assert "toilet_1" in loaded.graph.nodes


def _with_door(width: float | None) -> dict:
    data = two_rooms()
    doors = [] if width is None else [DoorRequest("living", "bedroom", width, 1.5)]
    data["walls"] = build_walls(data["rooms"], doors)
    return data


def test_a_door_the_agent_fits_through_connects_the_rooms():
    load_scene(_with_door(0.8))
    with pytest.raises(SceneError, match="rooms\\[1\\]: room 'bedroom' cannot be reached"):
        load_scene(_with_door(0.3))  # 0.3 m < the agent's 0.34 m diameter
    with pytest.raises(SceneError, match="cannot be reached"):
        load_scene(_with_door(None))


def test_furniture_in_a_doorway_cuts_the_room_off():
    data = two_rooms()
    data["objects"].append({"id": "wardrobe_1", "category": "wardrobe", "room": "bedroom", "position": [4.36, 1.5],
                            "yaw_deg": -90, "size": [1.2, 0.6, 2.0], "color": [245, 245, 245], "description": "x"})
    with pytest.raises(SceneError, match="cannot be reached"):
        load_scene(data)


def test_an_object_boxed_in_cannot_be_approached():
    data = two_rooms()
    # a plant in the corner behind the sofa's end, walled in by two wardrobes
    data["objects"] += [
        {"id": "plant_1", "category": "plant", "room": "living", "position": [0.3, 2.7], "yaw_deg": 0,
         "size": [0.4, 0.4, 1.0], "color": [190, 100, 60], "description": "x"},
        {"id": "wardrobe_1", "category": "wardrobe", "room": "living", "position": [0.3, 1.9], "yaw_deg": 0,
         "size": [0.5, 1.2, 2.0], "color": [245, 245, 245], "description": "x"},
        {"id": "wardrobe_2", "category": "wardrobe", "room": "living", "position": [1.45, 2.55], "yaw_deg": 90,
         "size": [0.8, 1.8, 2.0], "color": [245, 245, 245], "description": "x"},
    ]
    scene = load_scene(data)  # the nearest free floor is 0.56 m away, diagonally past a wardrobe
    with pytest.raises(SceneError, match="plant_1' cannot be approached: the nearest reachable floor is 0.5"):
        validate_scene(scene, ReachabilitySettings(approach_distance_m=0.4))


def test_free_space_shrinks_the_floor_by_the_agent_radius():
    scene = load_scene(two_rooms())
    space = free_space(scene)
    assert space.reachable.sum() <= space.navigable.sum() < space.floor.sum()
    # the living room's centre is reachable; a point 0.1 m from a wall is not navigable
    i, j = space.grid.cell_of(2.0, 1.8)
    assert space.reachable[i, j]
    i, j = space.grid.cell_of(0.15, 1.8)
    assert space.floor[i, j] and not space.navigable[i, j]
    assert np.all(space.navigable <= space.floor)


@pytest.mark.parametrize("name", ["compact_flat", "studio_plus"])
def test_the_simulator_occupancy_agrees_that_every_room_is_reachable(name):
    """The validator's raster and the simulator's exact-footprint grid see the same apartment."""
    from vlmnav_app.sim.occupancy import OccupancyGrid

    scene = load_named(name)
    grid = OccupancyGrid(scene_parts(scene))
    xs, ys = grid.cell_centers()
    labels = grid.components

    def in_room(room):
        x0, y0, x1, y1 = room.bounds
        return (xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)

    first = in_room(scene.rooms[0]) & (labels >= 0)
    main = np.bincount(labels[first]).argmax()
    for room in scene.rooms:
        assert (in_room(room) & (labels == main)).any(), room.id
    ours = free_space(scene).reachable.sum()
    assert abs(int((labels == main).sum()) - int(ours)) < 0.03 * ours  # same area to within 3 %
