"""The registered Gymnasium environments (vlmnav_app/gym_env.py): Gymnasium's own checker passes
with no error and no warning, random policies on the declared action space end their episodes,
the measures are the core's, and docs/SIMULATOR.md's random-agent loop runs as printed."""

from __future__ import annotations

import math
import re
import warnings
from contextlib import contextmanager
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.wrappers import TimeLimit

import vlmnav_app.gym_env  # noqa: F401  (registers the ids)
from vlmnav_app.core.measures import MeasureSet, SubtaskStart
from vlmnav_app.defaults import MAX_STEPS
from vlmnav_app.errors import UserError
from vlmnav_app.gym_env import ENV_IDS, GOAT_SUBTASKS, SUCCESS_REWARD
from vlmnav_app.types import Goal, Pose2D
from tests.sim.small_scenes import furnished_room

SIZE = {"width": 64, "height": 36}
DOC = Path(__file__).resolve().parents[2] / "docs" / "SIMULATOR.md"


def make(task: str, **kwargs):
    return gym.make(ENV_IDS[task], scene=kwargs.pop("scene", furnished_room()), **SIZE, **kwargs)


@contextmanager
def opened(task: str, **kwargs):
    env = make(task, **kwargs)
    try:
        yield env
    finally:
        env.close()


@pytest.mark.parametrize("task", sorted(ENV_IDS))
def test_gymnasiums_checker_passes_with_no_error_and_no_warning(task):
    with opened(task) as env:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(env.unwrapped)
        assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("task", sorted(ENV_IDS))
def test_the_registry_gives_the_step_budget_of_defaults(task):
    with opened(task) as env:
        assert isinstance(env, TimeLimit) or any(isinstance(w, TimeLimit) for w in _wrappers(env))
        budget = MAX_STEPS[task] * (GOAT_SUBTASKS if task == "goat" else 1)
        assert env.spec.max_episode_steps == budget


@pytest.mark.parametrize("task", sorted(ENV_IDS))
def test_a_random_policy_on_the_declared_action_space_ends_its_episode(task):
    with opened(task) as env:
        env.action_space.seed(3)
        obs, info = env.reset(seed=3)
        for step in range(env.spec.max_episode_steps):
            action = env.action_space.sample()
            assert env.action_space.contains(action)
            obs, reward, terminated, truncated, info = env.step(action)
            assert env.observation_space.contains(obs) and math.isfinite(reward)
            if terminated or truncated:
                break
        assert terminated or truncated, f"{task}: no end after {step + 1} steps"
        if task == "goat":
            assert info["subtask"] == GOAT_SUBTASKS - 1  # every subtask was run


def test_a_policy_that_never_stops_is_truncated_at_the_budget():
    with opened("objectnav") as env:
        env.reset(seed=0)
        for step in range(1, MAX_STEPS["objectnav"] + 1):
            _, _, terminated, truncated, info = env.step(np.array([0.5, 0.2, 0.0], np.float32))
            assert not terminated
            if truncated:
                break
        assert truncated and step == MAX_STEPS["objectnav"] and info["measures"]["steps"] == step
        assert info["measures"]["success"] == 0.0


def test_a_stop_in_the_success_region_is_the_core_measures_success():
    with opened("objectnav", goal="sofa") as env:
        sim = env.unwrapped.sim
        field = sim.goal_field(Goal.of_category("sofa"))
        rows, cols = np.nonzero(field.region)
        x, y = sim.occupancy.cell_to_world(rows[len(rows) // 2], cols[len(cols) // 2])
        obs, info = env.reset(seed=0, options={"start": (float(x), float(y), 0.0)})
        assert obs["goal"] == "sofa" and info["in_success_region"]
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        assert terminated and not truncated
        assert set(info["measures"]) == _measure_keys()  # the core's measures, all of them and only them
        assert info["measures"]["success"] == 1.0 and info["measures"]["steps"] == 1
        assert math.isclose(reward, SUCCESS_REWARD)


def test_moves_count_into_the_core_path_length_and_reward_is_progress():
    with opened("objectnav", goal="sofa") as env:
        env.reset(seed=1)
        total, before = 0.0, None
        for _ in range(4):
            obs, reward, _, _, info = env.step(np.array([0.2, 0.6, 0.0], np.float32))
            if before is not None:
                assert math.isclose(reward, before - info["distance_to_goal"], abs_tol=1e-9)
            before = info["distance_to_goal"]
            total = info["measures"]["path_length_m"]
        assert 0.0 < total <= 4 * 0.6 * env.unwrapped.max_forward_m + 1e-9


def test_goat_moves_on_to_the_next_goal_after_a_stop():
    with opened("goat", goals=["sofa", "the red sofa", "tv"]) as env:
        obs, info = env.reset(seed=0)
        assert obs["goal"] == "sofa" and info["subtask"] == 0
        stop = np.array([0.0, 0.0, 1.0], np.float32)
        obs, _, terminated, _, info = env.step(stop)
        assert not terminated and info["subtask"] == 0 and obs["goal"] == "the red sofa"
        obs, _, terminated, _, info = env.step(stop)
        assert not terminated and info["subtask"] == 1 and obs["goal"] == "TV"
        obs, _, terminated, _, info = env.step(stop)
        assert terminated and info["subtask"] == 2


def test_an_image_goal_is_observed_as_its_picture_and_tells_no_category():
    picture = np.full((20, 30, 3), 200, np.uint8)
    image_goal = Goal(kind="image", category="tv", instance_id="tv_1", image=picture)
    with opened("goat", goals=[Goal.of_category("sofa"), image_goal]) as env:
        obs, _ = env.reset(seed=0)
        assert obs["goal"] == "sofa" and not obs["goal_image"].any()
        obs, _, terminated, _, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        assert not terminated and obs["goal"] == "" and info["goal_kind"] == "object"
        assert obs["goal_image"].shape == (SIZE["height"], SIZE["width"], 3) and (obs["goal_image"] == 200).all()
        assert env.observation_space.contains(obs)
        _, _, _, _, info = env.step(np.array([0.0, 0.0, 1.0], np.float32))
        assert info["goal_kind"] == "image" and set(info["measures"]) == _measure_keys()
    with pytest.raises(UserError, match="needs its picture"):
        make("goat", goals=[Goal(kind="image", category="tv", instance_id="tv_1")])
    with pytest.raises(UserError, match="not located"):
        make("goat", goals=[Goal(kind="description", text="the bed", category="bed", instance_id="bed_9")])


def test_bad_arguments_are_one_line_user_errors():
    with pytest.raises(UserError, match="task"):
        vlmnav_app.gym_env.NavigationEnv(scene=furnished_room(), task="pointnav")
    with pytest.raises(UserError, match="no object .* matches|has no"):
        make("objectnav", goal="the purple elephant")
    with opened("objectnav") as env:
        env.reset(seed=0)
        with pytest.raises(UserError, match="three finite numbers"):
            env.step([0.1, 0.2])


def test_the_random_agent_loop_in_docs_runs_as_printed(capsys):
    text = DOC.read_text()
    section = text[text.index("## Gymnasium environments"):]
    snippet = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(snippet.strip().splitlines()) <= 12
    namespace: dict = {}
    exec(compile(snippet, str(DOC), "exec"), namespace)
    assert namespace["done"] and (namespace["terminated"] or namespace["truncated"])
    success, spl, steps = capsys.readouterr().out.split()
    assert success in ("0.0", "1.0") and 1 <= int(steps) <= MAX_STEPS["objectnav"]


def _measure_keys() -> set[str]:
    measures = MeasureSet()
    measures.reset(SubtaskStart(start=Pose2D(0.0, 0.0, 0.0), shortest_path_m=1.0, max_steps=1, goal_kind="object"))
    return set(measures.values())


def _wrappers(env):
    while hasattr(env, "env"):
        yield env
        env = env.env
