"""NavEnv: the reset/step contract, goals, success regions, determinism (the measures are the
core's: tests/core; the registered Gymnasium envs: tests/core/test_gym_env.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.sim import CameraConfig, NavEnv
from vlmnav_app.types import Goal, PolarAction, Pose2D

from .small_scenes import furnished_room, two_rooms_with_door

SMALL = CameraConfig(width=160, height=90)
INFO_KEYS = {"pose", "collided", "distance_travelled", "distance_to_goal", "in_success_region"}
ACTIONS = [PolarAction(0.3, 1.0), PolarAction(-1.2, 2.5), PolarAction(math.pi, 0.0), PolarAction(0.7, 3.0), PolarAction(0.0, 0.5)]


@pytest.fixture(scope="module")
def env():
    e = NavEnv(two_rooms_with_door(), camera=SMALL)
    yield e
    e.close()


def _run(seed):
    env = NavEnv(furnished_room(), camera=SMALL)
    try:
        obs, info = env.reset(seed=seed, goal=Goal(kind="object", category="sofa"))
        frames, poses = [obs], [info["pose"]]
        for action in ACTIONS:
            obs, _, _, _, info = env.step(action)
            frames.append(obs)
            poses.append(info["pose"])
        return frames, poses
    finally:
        env.close()


def test_same_seed_and_actions_give_the_same_poses_and_images():
    frames_a, poses_a = _run(5)
    frames_b, poses_b = _run(5)
    assert poses_a == poses_b
    for a, b in zip(frames_a, frames_b):
        assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth, b.depth)
        assert np.array_equal(a.instance_mask, b.instance_mask)
    _, poses_c = _run(6)
    assert poses_c[0] != poses_a[0]  # the seed does choose the start


def test_info_keys_and_step_contract(env):
    obs, info = env.reset(seed=0, start=Pose2D(1.0, 1.0, 0.0), goal=Goal(kind="object", category="sofa"))
    assert set(info) == INFO_KEYS and info["distance_travelled"] == 0.0
    assert obs.rgb.shape == (90, 160, 3) and env.observation_space["rgb"].shape == obs.rgb.shape
    obs, reward, terminated, truncated, info = env.step(PolarAction(0.0, 1.0))
    assert set(info) == INFO_KEYS  # no second set of measures: path length, steps, success are the core's
    assert not terminated and not truncated and not info["collided"]
    assert math.isclose(info["pose"].x, 2.0) and math.isclose(info["distance_travelled"], 1.0)
    assert reward > 0.5  # moved towards the sofa in the east room
    obs, reward, terminated, truncated, info = env.step(PolarAction(0.0, 5.0))  # into the wall
    assert info["collided"] and 0.0 < info["distance_travelled"] < 5.0
    assert obs.pose == info["pose"]


def test_array_actions_match_polar_actions(env):
    env.reset(seed=0, start=Pose2D(1.0, 1.0, 0.0))
    _, _, _, _, a = env.step(np.array([0.4, 1.0]))
    env.reset(seed=0, start=Pose2D(1.0, 1.0, 0.0))
    _, _, _, _, b = env.step(PolarAction(0.4, 1.0))
    assert a["pose"] == b["pose"]
    env.reset(seed=0, start=Pose2D(1.0, 1.0, 0.0))
    _, _, terminated, _, c = env.step(np.array([0.4, 1.0, 1.0], np.float32))  # (theta, r, stop)
    assert terminated and c["pose"] == Pose2D(1.0, 1.0, 0.0)
    assert env.action_space.contains(np.array([0.4, 1.0, 1.0], np.float32))
    with pytest.raises(UserError):
        env.step([1.0])
    with pytest.raises(UserError):
        env.step(PolarAction(0.0, -1.0))


def test_stop_in_the_region_is_a_success(env):
    field = env.goal_field(Goal(kind="object", category="sofa"))
    rows, cols = np.nonzero(field.region)
    x, y = env.occupancy.cell_to_world(rows[len(rows) // 2], cols[len(cols) // 2])
    env.reset(seed=0, start=Pose2D(float(x), float(y), 0.0), goal=Goal(kind="object", category="sofa"))
    _, _, terminated, _, info = env.step(PolarAction.stop_action())
    assert terminated and info["in_success_region"] and info["distance_travelled"] == 0.0
    assert info["distance_to_goal"] == 0.0


def test_stop_far_away_is_not(env):
    env.reset(seed=0, start=Pose2D(1.0, 4.0, 0.0), goal=Goal(kind="object", category="sofa"))
    _, _, terminated, _, info = env.step(PolarAction.stop_action())
    assert terminated and not info["in_success_region"] and info["distance_to_goal"] > 3.0


def test_sampled_start_can_reach_the_goal(env):
    goal = Goal(kind="description", text="the red sofa", instance_id="sofa_1")
    for seed in range(5):
        _, info = env.reset(seed=seed, goal=goal)
        assert math.isfinite(info["distance_to_goal"]) and info["distance_to_goal"] >= 1.0
        assert env.occupancy.is_navigable(info["pose"].x, info["pose"].y)


def test_goals_that_cannot_be_met_are_user_errors(env):
    with pytest.raises(UserError, match="no 'toilet'"):
        env.goal_field(Goal(kind="object", category="toilet"))
    with pytest.raises(UserError, match="instance_id"):
        env.goal_field(Goal(kind="description", text="the sofa"))
    with pytest.raises(UserError, match="no object 'bed_9'"):
        env.goal_field(Goal(kind="image", instance_id="bed_9"))
    with pytest.raises(UserError, match="inside an obstacle"):
        env.reset(start=Pose2D(4.0, 1.0, 0.0))  # in the dividing wall


def test_without_sliding_the_env_stops_at_contact():
    results = {}
    for slide in (True, False):
        env = NavEnv(two_rooms_with_door(), camera=SMALL, allow_slide=slide)
        try:
            env.reset(start=Pose2D(3.0, 0.6, math.pi / 4))  # 45 degrees at the dividing wall
            results[slide] = env.step(PolarAction(0.0, 2.0))[4]
        finally:
            env.close()
    assert results[True]["collided"] and results[False]["collided"]
    assert results[True]["distance_travelled"] > results[False]["distance_travelled"] + 0.3


def test_set_goal_keeps_the_pose(env):
    env.reset(seed=0, start=Pose2D(2.0, 2.0, 0.0), goal=Goal(kind="object", category="sofa"))
    env.step(PolarAction.stop_action())
    info = env.set_goal(Goal(kind="object", category="sofa"))
    assert info["pose"] == Pose2D(2.0, 2.0, 0.0) and set(info) == INFO_KEYS


def test_an_env_on_a_shared_world_costs_little_memory(env):
    # eval --concurrency builds one env per episode in flight on one world per scene; each env
    # used to hold a Gymnasium observation space of full-size bound arrays (4.4 MB at 512x288).
    import tracemalloc

    camera = CameraConfig(width=512, height=288)
    first = NavEnv(two_rooms_with_door(), camera=camera)
    try:
        tracemalloc.start()
        before = tracemalloc.get_traced_memory()[0]
        more = [NavEnv(first.scene, camera=camera, world=first.world, maps=first.maps) for _ in range(4)]
        per_env = (tracemalloc.get_traced_memory()[0] - before) / len(more)
        tracemalloc.stop()
        assert per_env < 1_000_000, f"{per_env / 1e6:.1f} MB per env"
        assert more[0].observation_space["rgb"].shape == (288, 512, 3)
        obs, _ = more[0].reset(seed=0, start=Pose2D(1.0, 1.0, 0.0))
        assert more[0].observation_space.contains({"rgb": obs.rgb, "depth": obs.depth, "instance_mask": obs.instance_mask})
    finally:
        first.close()
