"""The method's own failure modes, with the fair oracle choosing, in the simulator (issue 12):
the two ObjectNav pocket episodes, whose way out is a gap only a few cm wider than the body
(the 5 cm footprint grid rejects it), and the pose there that offered no move at any heading."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from vlmnav_app.evaluation.episode_io import load_episode_set
from vlmnav_app.evaluation.episode_loop import run_episode
from vlmnav_app.core.build import build_agent, build_backend, method_settings
from vlmnav_app.evaluation.resources import WorkerResources
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.types import Pose2D

EPISODES = Path(__file__).resolve().parents[2] / "episodes" / "objectnav_v1.json"
SETTINGS = EvalSettings.of(task="objectnav", method="vlmnav", vlm="oracle", success_distance_m=1.2)


@pytest.fixture(scope="module")
def resources():
    res = WorkerResources(SETTINGS, EPISODES.parent)
    yield res
    res.close()


@pytest.fixture(scope="module")
def episodes():
    return {e.id: (i, e) for i, e in enumerate(load_episode_set(EPISODES).episodes)}


@pytest.mark.parametrize("episode_id", ["corner_flat-000", "studio_plus-002"])
def test_pocket_episodes_succeed(episode_id, episodes, resources):
    index, episode = episodes[episode_id]
    record = run_episode(episode, index, SETTINGS, resources, lambda steps: None)
    assert record["status"] == "ok", record["error"]
    assert record["success"] == 1.0 and record["path_length_m"] > 1.0


def test_the_pocket_start_offers_a_move_at_every_heading(episodes, resources):
    """corner_flat-000's start: footprint offers no move at any of 8 headings; the paper's rays
    (the stuck fallback) offer one, and the collision-checked, sliding body gets out."""
    _, episode = episodes["corner_flat-000"]
    goal = episode.goals[0].to_goal()
    settings = SETTINGS.episode
    with resources.env(episode.scene) as env:
        for heading in range(8):
            start = Pose2D(episode.start.x, episode.start.y, math.radians(45.0 * heading))
            obs, _ = env.reset(seed=0, start=start, goal=goal)
            agent = build_agent(settings, build_backend(settings, 0), 0)
            agent.reset(goal)
            proposal = agent.propose(obs)
            assert any(c.kind == "move" for c in proposal.candidates), f"no move at heading {45 * heading} deg"


def test_the_stuck_fallback_is_off_without_sliding():
    """Its ray moves collide by construction: without sliding they stop at contact, and from
    contact the next footprint moves collide too (ObjectNav oracle, no slide: 82.5% and 0.43
    collisions per step with it, 90.0% and 0.002 without, docs/METHOD.md)."""
    assert method_settings(SETTINGS.episode, 0).navigability.stuck_fallback == "ray"
    no_slide = EvalSettings.of(task="objectnav", method="vlmnav", vlm="oracle", allow_slide=False)
    assert method_settings(no_slide.episode, 0).navigability.stuck_fallback is None
