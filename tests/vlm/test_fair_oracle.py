"""The fair oracle in a real pybullet world: it values a move where the collision-checked body
would really end (a dry run that changes nothing), so it refuses a move through a wall that the
nominal-endpoint oracle took."""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb
import pytest

from tests.sim.small_scenes import WALL, FLOOR, _box_walls, obj
from vlmnav_app.method import geometry
from vlmnav_app.method.parsing import parse_action
from vlmnav_app.scenes.schema import Door, Room, Scene, Wall
from vlmnav_app.sim import CameraConfig, NavEnv
from vlmnav_app.types import Goal, PolarAction, Pose2D
from vlmnav_app.vlm.oracle import OracleBackend
from vlmnav_app.vlm.protocol import CallContext

IMAGE = np.zeros((8, 8, 3), np.uint8)
START = Pose2D(3.2, 1.0, 0.0)  # west room, facing the dividing wall at x = 4
THROUGH_WALL = 0.0  # straight east: the nominal endpoint lies right beside the sofa
TOWARD_DOOR = math.radians(70.0)  # the door is at the north end of the wall


def goal_behind_a_wall() -> Scene:
    """[0, 8] x [0, 5] split at x = 4; the only door is at y in [3.8, 4.8]; a sofa just east
    of the wall, opposite the start."""
    rooms = (
        Room(id="west", type="bedroom", bounds=(0.0, 0.0, 4.0, 5.0), floor=FLOOR),
        Room(id="east", type="living_room", bounds=(4.0, 0.0, 8.0, 5.0), floor=FLOOR),
    )
    walls = _box_walls(0, 0, 8, 5) + [
        Wall(start=(4.0, 0.0), end=(4.0, 5.0), material=WALL, doors=(Door(offset=3.8, width=1.0),))
    ]
    sofa = obj("sofa_1", "sofa", "east", 5.9, 1.0, (0.9, 1.8, 0.8), color=(160, 60, 60))
    return Scene(name="goal_behind_a_wall", rooms=rooms, walls=tuple(walls), objects=(sofa,))


@pytest.fixture(scope="module")
def env():
    e = NavEnv(goal_behind_a_wall(), camera=CameraConfig(width=160, height=90), allow_slide=True)
    e.reset(seed=0, start=START, goal=Goal(kind="object", category="sofa"))
    yield e
    e.close()


def _call(r: float = 1.7) -> CallContext:
    endpoints = {}
    for number, theta in ((1, TOWARD_DOOR), (2, THROUGH_WALL)):
        x, y = geometry.polar_to_world(START, theta, r)
        endpoints[number] = (float(x), float(y))
    return CallContext(kind="action", valid_actions=(0, 1, 2), endpoints={0: None, **endpoints},
                       pose=START.as_tuple(), turns={0: math.pi})


def _choice(oracle: OracleBackend) -> int:
    response = oracle.generate([IMAGE], "", context=_call())
    assert response.ok, response.error
    parsed = parse_action(response.text, (0, 1, 2))
    assert parsed.valid, parsed.reason
    return int(parsed.value)


def test_the_scene_puts_the_wall_between_the_arrow_and_its_endpoint(env):
    field = env.goal_field(env.goal)
    through = _call().endpoints[2]
    assert field.distance(*through) < 0.5  # nominally the arrow ends almost at the goal
    blocked = env.dry_run_move(START, THROUGH_WALL, 1.7)
    assert blocked.collided and blocked.pose.x < 4.0  # the body stops at (or slides along) the wall


def test_fair_oracle_refuses_the_move_through_the_wall(env):
    blind = OracleBackend()
    blind.set_goal_field(env.goal_field(env.goal))
    assert _choice(blind) == 2  # the old oracle: "action 2 ends 0.x m from the goal"

    fair = OracleBackend()
    fair.set_ground_truth(env.goal_field(env.goal), env.dry_run_move)
    assert _choice(fair) == 1  # toward the door
    text = fair.generate([IMAGE], "", context=_call()).text
    assert "Blocked by an obstacle" in text and "2" in text.split("Blocked by an obstacle")[1]


def test_dry_run_changes_nothing(env):
    pose, last = env.pose, env.last_observation  # the simulator keeps no counters (core/measures do)
    bodies = [pb.getBasePositionAndOrientation(b, physicsClientId=env.world.client)
              for b in range(pb.getNumBodies(physicsClientId=env.world.client))]
    for theta in (THROUGH_WALL, TOWARD_DOOR, math.pi):
        env.dry_run_move(START, theta, 1.7)
    assert env.pose == pose
    assert env.last_observation is last
    assert bodies == [pb.getBasePositionAndOrientation(b, physicsClientId=env.world.client)
                      for b in range(pb.getNumBodies(physicsClientId=env.world.client))]
    # and the real step afterwards is the one the dry run predicted
    predicted = env.dry_run_move(env.pose, THROUGH_WALL, 1.7)
    _, _, _, _, info = env.step(PolarAction(theta=THROUGH_WALL, r=1.7))
    assert info["pose"] == predicted.pose and info["collided"] == predicted.collided


def test_dry_run_follows_the_episode_sliding_setting(env):
    diagonal = math.radians(-30.0)  # into the wall at an angle: slides along it with sliding on
    slide = env.dry_run_move(START, diagonal, 1.7)
    env.allow_slide = False
    try:
        stuck = env.dry_run_move(START, diagonal, 1.7)
    finally:
        env.allow_slide = True
    assert slide.collided and stuck.collided
    assert slide.distance_travelled > stuck.distance_travelled + 0.1

