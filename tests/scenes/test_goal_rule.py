"""One goal-satisfaction rule (scenes/goals.goal_instances) that the simulator uses too, and one
factory for object goals (Goal.of_category)."""

from __future__ import annotations

import pytest

from vlmnav_app.scenes.goals import goal_instances, resolve_goal
from vlmnav_app.sim import CameraConfig, NavEnv
from vlmnav_app.types import Goal

from tests.sim.small_scenes import box_room, obj

SMALL = CameraConfig(width=64, height=36)


def two_sofas():
    return box_room(objects=[
        obj("sofa_1", "sofa", "room", 4.5, 1.0, (2.0, 0.9, 0.8), color=(160, 60, 60)),
        obj("sofa_2", "sofa", "room", 1.5, 4.0, (2.0, 0.9, 0.8), color=(60, 60, 160)),
        obj("plant_1", "plant", "room", 5.0, 4.0, (0.5, 0.5, 1.2), color=(40, 140, 50)),
    ])


@pytest.fixture(scope="module")
def env():
    e = NavEnv(two_sofas(), camera=SMALL)
    yield e
    e.close()


GOALS = [
    Goal.of_category("sofa"),
    Goal(kind="object", text="sofa", category="sofa", instance_id="sofa_2"),  # any sofa still counts
    Goal(kind="object", text="sofa"),  # an object goal named by its text only
    Goal(kind="description", text="the blue sofa", category="sofa", instance_id="sofa_2"),
    Goal(kind="image", category="sofa", instance_id="sofa_1"),
]


@pytest.mark.parametrize("goal", GOALS, ids=lambda g: f"{g.kind}-{g.instance_id}-{g.category}")
def test_the_scene_and_the_simulator_agree_on_what_satisfies_a_goal(env, goal):
    assert sorted(o.id for o in goal_instances(env.scene, goal)) == sorted(env.goal_instances(goal))


def test_an_object_goal_is_every_instance_of_its_category():
    scene = two_sofas()
    pinned = Goal(kind="object", text="sofa", category="sofa", instance_id="sofa_2")
    assert [o.id for o in goal_instances(scene, pinned)] == ["sofa_1", "sofa_2"]
    assert [o.id for o in goal_instances(scene, Goal(kind="description", text="a sofa"))] == []
    assert goal_instances(scene, None) == []


def test_one_factory_for_object_goals():
    assert Goal.of_category("tv") == Goal(kind="object", text="tv", category="tv")
    assert Goal.of_category("tv", text="TV").text == "TV"
    assert resolve_goal(two_sofas(), "the sofa").goal == Goal.of_category("sofa", text="sofa")
