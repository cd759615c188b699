"""Furniture builders: parts inside the declared box, owned by the object, recognisable build."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.scenes.catalog import list_scenes, load_named
from vlmnav_app.scenes.categories import CATEGORIES
from vlmnav_app.scenes.furniture import BUILDERS, object_parts
from vlmnav_app.scenes.parts import rgb01, scene_parts
from vlmnav_app.scenes.schema import ObjectInstance

TOLERANCE = 1e-6


def _instance(name: str, scale=(1.0, 1.0, 1.0), yaw_deg: float = 0.0, color=(200, 30, 30)) -> ObjectInstance:
    size = tuple(round(v * s, 4) for v, s in zip(CATEGORIES[name].size, scale))
    return ObjectInstance(f"{name}_7", name, "room", (1.5, -2.0), yaw_deg, size, color, "x")  # type: ignore[arg-type]


def _local_extents(obj: ObjectInstance, part) -> tuple[float, float, float, float, float, float]:
    """A part's extent in the object's frame: (x0, x1, y0, y1, z0, z1)."""
    yaw = math.radians(obj.yaw_deg)
    dx, dy = part.position[0] - obj.position[0], part.position[1] - obj.position[1]
    lx, ly = math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy
    if part.shape == "box":
        rel = part.yaw - yaw  # boxes may be turned within the object
        c, s = abs(math.cos(rel)), abs(math.sin(rel))
        hx = (c * part.size[0] + s * part.size[1]) / 2
        hy = (s * part.size[0] + c * part.size[1]) / 2
        hz = part.size[2] / 2
    else:
        hx = hy = part.size[0] / 2
        hz = part.size[2] / 2 if part.shape == "cylinder" else part.size[0] / 2
    z = part.position[2]
    return (lx - hx, lx + hx, ly - hy, ly + hy, z - hz, z + hz)


def _assert_inside(obj: ObjectInstance, parts) -> None:
    w, d, h = obj.size
    for part in parts:
        x0, x1, y0, y1, z0, z1 = _local_extents(obj, part)
        assert min(part.size) > 0, (obj.id, part)
        assert -w / 2 - TOLERANCE <= x0 and x1 <= w / 2 + TOLERANCE, (obj.category, part)
        assert -d / 2 - TOLERANCE <= y0 and y1 <= d / 2 + TOLERANCE, (obj.category, part)
        assert -TOLERANCE <= z0 and z1 <= h + TOLERANCE, (obj.category, part)


def test_every_category_has_a_builder():
    assert set(BUILDERS) == set(CATEGORIES)


@pytest.mark.parametrize("name", list(CATEGORIES))
@pytest.mark.parametrize("scale", [(1, 1, 1), (0.7, 0.8, 0.75), (1.4, 1.3, 1.25)])
@pytest.mark.parametrize("yaw_deg", [0.0, 37.0, 90.0, -135.0])
def test_parts_stay_inside_the_declared_box(name, scale, yaw_deg):
    obj = _instance(name, scale, yaw_deg)
    parts = object_parts(obj)
    assert len(parts) >= 3, "a single box does not read as furniture"
    _assert_inside(obj, parts)
    assert {p.owner for p in parts} == {obj.id}
    assert {p.category for p in parts} == {name}
    assert any(p.color == rgb01(obj.color) for p in parts), "the object's colour paints some part"


@pytest.mark.parametrize("name", list_scenes())
def test_bundled_objects_fit_their_boxes(name):
    scene = load_named(name)
    for obj in scene.objects:
        _assert_inside(obj, object_parts(obj))
    owners = {p.owner for p in scene_parts(scene)}
    assert {o.id for o in scene.objects} <= owners


# --- recognisable proportions ------------------------------------------------------------------


def _parts(name, **kw):
    obj = _instance(name, **kw)
    return obj, object_parts(obj)


def _top(p):
    return p.position[2] + (p.size[2] if p.shape != "sphere" else p.size[0]) / 2


def _bottom(p):
    return p.position[2] - (p.size[2] if p.shape != "sphere" else p.size[0]) / 2


def test_bed_has_frame_mattress_pillows_and_headboard():
    obj, parts = _parts("bed")
    w, d, h = obj.size
    headboard = [p for p in parts if p.size[0] >= 0.95 * w and p.size[1] < 0.15 and _top(p) >= h - 1e-6]
    assert headboard, "a full-width headboard as tall as the bed"
    pillows = [p for p in parts if p.color[0] > 0.9 and p.color[1] > 0.9 and p.size[0] < w / 2 + 0.01 and _bottom(p) > 0.3]
    assert len(pillows) == 2
    blanket = [p for p in parts if p.color == rgb01(obj.color)]
    assert blanket and all(_bottom(p) > 0.2 for p in blanket), "the blanket lies on the mattress"


def test_sofa_has_a_seat_a_back_and_two_arms():
    obj, parts = _parts("sofa")
    w, d, h = obj.size
    back = [p for p in parts if p.size[0] >= 0.95 * w and _top(p) >= h - 1e-6]
    arms = [p for p in parts if p.size[1] >= 0.95 * d and p.size[0] < 0.3 * w and _top(p) > 0.5 * h]
    assert back and len(arms) == 2


def test_chair_has_four_legs_a_seat_and_a_back():
    obj, parts = _parts("chair")
    w, d, h = obj.size
    legs = [p for p in parts if _bottom(p) <= 1e-6 and p.size[0] < 0.1 and p.size[1] < 0.1]
    seat = [p for p in parts if p.size[0] > 0.8 * w and p.size[1] > 0.8 * d and 0.35 * h < p.position[2] < 0.6 * h]
    back = [p for p in parts if p.size[0] > 0.8 * w and _top(p) >= h - 1e-6 and p.size[2] > 0.3 * h]
    assert len(legs) == 4 and seat and back


def test_toilet_is_white_with_a_bowl_and_a_tank():
    obj, parts = _parts("toilet", color=(245, 245, 245))
    assert any(p.shape == "cylinder" and p.size[0] >= 0.9 * obj.size[0] for p in parts)  # the bowl
    assert any(p.shape == "box" and _top(p) >= 0.95 * obj.size[2] and p.size[0] >= 0.9 * obj.size[0] for p in parts)
    assert sum(min(p.color) > 0.8 for p in parts) >= len(parts) - 1


def test_tv_is_a_thin_dark_screen_on_a_stand():
    obj, parts = _parts("tv", color=(30, 30, 30))
    screens = [p for p in parts if p.size[0] >= 0.9 * obj.size[0] and p.size[1] <= 0.06 and p.size[2] > 0.4]
    assert screens and all(max(p.color) < 0.2 for p in screens)
    assert any(_bottom(p) <= 1e-6 for p in parts) and all(_bottom(p) > 0.4 for p in screens)


def test_plant_is_a_pot_with_green_foliage():
    obj, parts = _parts("plant")
    pot = [p for p in parts if p.shape == "cylinder" and _bottom(p) <= 1e-6 and p.color == rgb01(obj.color)]
    foliage = [p for p in parts if p.shape == "sphere" and p.color[1] > p.color[0] and p.color[1] > p.color[2]]
    assert pot and len(foliage) >= 2
    assert max(_top(p) for p in foliage) >= obj.size[2] - 1e-6


def test_fridge_is_tall_with_a_handle_and_bathtub_has_a_rim():
    obj, parts = _parts("fridge", color=(245, 245, 245))
    assert max(_top(p) for p in parts) >= obj.size[2] - 1e-6 and obj.size[2] > 1.5
    assert any(max(p.color) < 0.2 and p.size[0] < 0.05 for p in parts), "a dark handle on a white fridge"
    obj, parts = _parts("bathtub", color=(245, 245, 245))
    rims = [p for p in parts if p.size[2] > 0.8 * obj.size[2] and min(p.size[0], p.size[1]) < 0.1]
    assert len(rims) == 4


def test_textures_are_deterministic_and_coloured():
    from vlmnav_app.scenes.textures import TEXTURES, texture_image

    for name in TEXTURES:
        image = texture_image(name, (150, 110, 70), 64)
        assert image.shape == (64, 64, 3) and image.dtype == np.uint8
        assert np.array_equal(image, texture_image(name, (150, 110, 70), 64))
        assert abs(image[..., 0].mean() - 150) < 40
