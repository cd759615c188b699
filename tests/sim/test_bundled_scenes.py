"""Every bundled scene: each instance's success region is non-empty and reachable from every
room; a short seeded walk renders and moves without error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.scenes.catalog import list_scenes, load_named
from vlmnav_app.sim import CameraConfig, NavEnv
from vlmnav_app.types import Goal, PolarAction

pytestmark = pytest.mark.slow


def _scenes():
    return list_scenes()


def _room_cells(env, room):
    xs, ys = env.occupancy.cell_centers()
    x0, y0, x1, y1 = room.bounds
    return env.occupancy.free & (xs >= x0) & (xs <= x1) & (ys >= y0) & (ys <= y1)


@pytest.mark.parametrize("name", _scenes())
def test_every_instance_is_reachable_from_every_room(name):
    env = NavEnv(load_named(name), camera=CameraConfig(width=64, height=36))
    try:
        problems = []
        room_cells = {}
        for room in env.scene.rooms:
            cells = _room_cells(env, room)
            if not cells.any():
                problems.append(f"room {room.id} has no navigable cell")
                continue
            rows, cols = np.nonzero(cells)
            mid = len(rows) // 2
            room_cells[room.id] = env.occupancy.cell_to_world(rows[mid], cols[mid])
        for obj in env.scene.objects:
            field = env.goal_field(Goal(kind="description", text=obj.description, instance_id=obj.id))
            if field.empty:
                problems.append(f"{obj.id} ({obj.category}) has an empty success region")
                continue
            for room_id, (x, y) in room_cells.items():
                if not math.isfinite(field.distance(float(x), float(y))):
                    problems.append(f"{obj.id} unreachable from room {room_id}")
        assert not problems, f"{name}: " + "; ".join(problems)
    finally:
        env.close()


@pytest.mark.parametrize("name", list_scenes())
def test_seeded_walk(name):
    env = NavEnv(load_named(name), camera=CameraConfig(width=96, height=54))
    try:
        category = env.scene.objects[0].category
        obs, info = env.reset(seed=0, goal=Goal(kind="object", category=category))
        rng = np.random.default_rng(0)
        for _ in range(5):
            action = PolarAction(float(rng.uniform(-1.5, 1.5)), float(rng.uniform(0.0, 1.5)))
            obs, _, _, _, info = env.step(action)
            assert env.body.is_free(info["pose"].x, info["pose"].y)
        ids = set(np.unique(obs.instance_mask)) - {-1}
        assert all(i in obs.instance_categories for i in ids)
    finally:
        env.close()
