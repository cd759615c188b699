"""The core's stepper on a real pybullet world with real agents and the offline backends: one
episode gives one trajectory whichever front end runs it (console, `episode`, `eval`), GOAT
subtasks keep the pose, a human's choice overrides the VLM's, and every event is strict JSON."""

import json

import pytest

from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.web.serve_settings import console_settings
from vlmnav_app.core.build import build_episode
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.evaluation.episode_loop import run_episode as eval_episode
from vlmnav_app.evaluation.episode_set import Episode, GoalSpec
from vlmnav_app.evaluation.resources import WorkerResources
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.runner import run_episode as runner_episode
from vlmnav_app.types import Goal, PolarAction

SCENE = "compact_flat"


def console_trajectory(method: str, vlm: str, category: str, seed: int):
    """Auto-step a console session to the end; its start pose and every executed step's pose."""
    session = EpisodeSession(console_settings(vlm=vlm, method=method, scene=SCENE, seed=seed, mode="auto"))
    try:
        session.load()
        session.set_goal(Goal(kind="object", text=category, category=category))
        session.new_episode(seed=seed)
        start = session.start_pose
        while not session.counters.done:
            session.auto_step()
        counters = session.counters
        return start, [tuple(round(v, 4) for v in xy) for xy in counters.trajectory[1:]], counters.success
    finally:
        session.close()


def runner_trajectory(method: str, vlm: str, category: str, seed: int, start):
    parts = build_episode(EpisodeSettings(method=method, vlm=vlm), SCENE, seed=seed)
    lines = []
    try:
        result = runner_episode(parts.env, parts.agent, parts.backend,
                                Goal(kind="object", text=category, category=category),
                                seed=seed, start=start, on_step=lines.append)
    finally:
        parts.close()
    return [tuple(line["event"]["outcome"]["pose"][:2]) for line in lines], result.success


def eval_trajectory(method: str, vlm: str, category: str, seed: int, start, monkeypatch):
    # eval derives each episode's seed from its id; pin it so all three front ends share one seed
    monkeypatch.setattr("vlmnav_app.evaluation.episode_loop.episode_seed", lambda base, episode_id: seed)
    settings = EvalSettings.of(method=method, vlm=vlm, random_stop_probability=0.0)
    resources = WorkerResources(settings, None)
    lines = []
    try:
        episode = Episode(id="probe", scene=SCENE, start=start, goals=(GoalSpec(kind="object", category=category),))
        record = eval_episode(episode, 0, settings, resources, lines.extend)
    finally:
        resources.close()
    assert record["status"] == "ok", record.get("error")
    return [tuple(line["event"]["outcome"]["pose"][:2]) for line in lines], bool(record["success"])


@pytest.mark.parametrize("method, vlm, category, seed", [("vlmnav", "oracle", "bed", 3), ("vlmnav", "random", "sofa", 7)])
def test_console_episode_and_eval_walk_the_same_trajectory(method, vlm, category, seed, monkeypatch):
    """The random policy is reseeded per episode by the core: on the old code the console's was
    seeded once at load (seed 0) and never reset, so its walk differed from `episode`'s."""
    start, console_walk, console_success = console_trajectory(method, vlm, category, seed)
    runner_walk, runner_success = runner_trajectory(method, vlm, category, seed, start)
    eval_walk, eval_success = eval_trajectory(method, vlm, category, seed, start, monkeypatch)
    assert len(console_walk) >= 2
    assert console_walk == runner_walk == eval_walk
    assert bool(console_success) == runner_success == eval_success


@pytest.fixture
def parts():
    built = build_episode(EpisodeSettings(method="vlmnav", vlm="oracle", max_steps=40), SCENE, seed=0)
    yield built
    built.close()


def test_goat_subtasks_start_where_the_last_ended_and_measure_afresh(parts):
    stepper = parts.stepper
    stepper.reset(Goal(kind="object", text="bed", category="bed"), seed=0)
    while not stepper.done:
        stepper.step()
    first = stepper.values()
    assert first["success"] == 1.0 and stepper.end_reason == "stop"
    ended = stepper.pose
    tiles = parts.agent.map.tile_count
    assert tiles > 0
    stepper.next_subtask(Goal(kind="object", text="sofa", category="sofa"), keep_map=True)
    assert stepper.pose == ended and stepper.subtask == 1 and stepper.steps == 0 and not stepper.done
    assert stepper.values()["shortest_path_m"] == pytest.approx(stepper.distance_to_goal())
    assert parts.agent.map.tile_count == tiles  # keep_map: the explored map survives
    event = stepper.step().event
    assert event.subtask == 1 and event.index == 0 and event.outcome.pose_before == ended


def test_a_human_choice_overrides_the_vlm_and_the_event_says_both(parts):
    stepper = parts.stepper
    stepper.reset(Goal(kind="object", text="bed", category="bed"), seed=0)
    decision = stepper.decide()
    other = next(c.number for c in stepper.propose().candidates if c.number != decision.action)
    result = stepper.commit(chosen=other, chooser="human")
    event = result.event
    assert result.proposal is not None and result.decision is decision  # what the step was made from
    assert event.executed.number == other and event.executed.chooser == "human"
    assert event.vlm_choice == (-1 if decision.stop else decision.action)
    assert event.usage.vlm_calls == 2  # the VLM was asked (action + stop questions)
    line = json.dumps(event.to_json(), allow_nan=False)  # strict JSON: a replay can store it
    assert json.loads(line)["outcome"]["pose"] == [round(v, 4) for v in event.outcome.pose.as_tuple()]


def test_teleop_is_not_a_step_of_the_budget_and_is_not_committed_to_the_agent(parts):
    stepper = parts.stepper
    stepper.reset(Goal(kind="object", text="bed", category="bed"), seed=0)
    result = stepper.teleop(PolarAction.turn(0.3))
    event = result.event
    assert result.proposal is None and result.map_image is None
    assert stepper.steps == 0 and stepper.teleop_moves == 1
    assert event.executed.chooser == "teleop" and event.record is None
    assert parts.agent.step_index == 0  # the agent saw no chosen action


def test_the_budget_ends_a_subtask_and_further_steps_are_refused(parts):
    from vlmnav_app.errors import UserError

    stepper = build_episode(EpisodeSettings(vlm="oracle", max_steps=2), SCENE, seed=0)
    try:
        stepper.stepper.reset(Goal(kind="object", text="bed", category="bed"), seed=0)
        stepper.stepper.step()
        stepper.stepper.step()
        assert stepper.stepper.done and stepper.stepper.end_reason == "max_steps"
        assert stepper.stepper.values()["success"] == 0.0
        with pytest.raises(UserError, match="step budget"):
            stepper.stepper.step()
    finally:
        stepper.close()
