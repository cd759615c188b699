"""One evaluation episode: reset once, then each goal (subtask) in turn, without resetting the pose.

The core's stepper runs the subtasks (`vlmnav_app.core.stepper`): per subtask the goal's geodesic
field gives l (shortest path from where the subtask starts) and the success region; the agent gets
`reset(goal)` (its explored map starts empty, as when docs/RESULTS.md was measured); then at most
`max_steps` agent steps. A stop ends the subtask (in GOAT the next subtask starts from there); the
core's measures decide success from where the stop was called. This module writes each step in
the one run format (core/run_format.py) and builds the episode record. An episode that raises is recorded as a
failure (every subtask scored 0) with its error - never dropped.
"""

from __future__ import annotations

import math
import time
import traceback
from contextlib import nullcontext
from typing import Any, Callable

from ..core.build import build_agent, build_backend
from ..core.events import pose_json
from ..core.replay_log import StepReplayLog
from ..core.stepper import EpisodeStepper, StepResult
from ..errors import UserError
from .cpu_turns import CpuTurns
from .episode_set import Episode
from .resources import WorkerResources, code_digest, episode_seed
from .settings import EvalSettings

StepSink = Callable[[list[dict[str, Any]]], None]


def run_episode(
    episode: Episode,
    index: int,
    settings: EvalSettings,
    resources: WorkerResources,
    on_steps: StepSink,
    replay: StepReplayLog | None = None,
    turns: CpuTurns | None = None,
) -> dict[str, Any]:
    """Run one episode and return its record; any exception becomes a failure record. `replay`
    adds what a replay needs to each step line (and writes the step's images); with `turns`
    (episodes in flight in threads) the episode works in its turn at the CPU and waits for the
    model outside it."""
    started = time.monotonic()
    seed = episode_seed(settings.seed, episode.id)
    progress: dict[str, Any] = {"subtasks": [], "steps": 0}
    try:
        with turns.turn() if turns is not None else nullcontext():
            _run(episode, settings, resources, seed, _with_replay(on_steps, replay, index), progress,
                 turns.away if turns is not None else nullcontext)
        status, error = "ok", None
    except Exception as exc:  # noqa: BLE001 - recorded as a failure, never dropped
        status = "error"
        error = f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}".strip()
        progress["traceback"] = traceback.format_exc(limit=8)[-4000:]
    return _episode_record(episode, index, settings, seed, status, error, progress, time.monotonic() - started)


def _with_replay(on_steps: StepSink, replay: StepReplayLog | None, index: int):
    """The step sink the loop calls: (env, episode id, result) -> the step's line in the run
    format, with its replay images written first (when `replay` is given)."""
    log = replay if replay is not None else StepReplayLog(None, images=False)

    def sink(env: Any, episode_id: str, result: StepResult) -> None:
        event = result.event
        on_steps([log.step_line(env, result, episode_id, f"e{index:05d}_t{event.subtask:02d}_s{event.index:04d}")])
    return sink


def _run(episode, settings, resources, seed, on_steps, progress, waiting) -> None:
    with resources.env(episode.scene) as env:
        _run_on(env, episode, settings, seed, on_steps, progress, waiting)


def _run_on(env, episode, settings, seed, on_steps, progress, waiting) -> None:
    episode_settings = settings.episode
    backend = build_backend(episode_settings, seed)
    agent = build_agent(episode_settings, backend, seed)
    stepper = EpisodeStepper(env, agent, backend, max_steps=episode_settings.max_steps, waiting=waiting)
    for subtask_index, spec in enumerate(episode.goals):
        goal = spec.to_goal()
        if subtask_index == 0:
            stepper.reset(goal, seed=seed, start=episode.start)
        else:
            stepper.next_subtask(goal)  # GOAT: the next subtask starts where the last one ended
        if not stepper.located:
            raise UserError(f"episode {episode.id}: subtask {subtask_index}'s goal is not in scene {episode.scene!r}")
        while not stepper.done:
            result = stepper.step()
            progress["steps"] += 1
            on_steps(env, episode.id, result)
        values = stepper.values()
        values.update(
            {
                "goal_kind": spec.kind,
                "category": spec.category,
                "instance_id": spec.instance_id,
                "final_distance_m": stepper.distance_to_goal(),
                "final_pose": pose_json(stepper.pose),
            }
        )
        progress["subtasks"].append(values)


def failed_subtasks(episode: Episode) -> list[dict[str, Any]]:
    """The subtask records of an episode that raised: every subtask failed."""
    return [
        {"goal_kind": g.kind, "category": g.category, "instance_id": g.instance_id, "success": 0.0, "spl": 0.0,
         "stopped": False, "steps": 0, "error": True}
        for g in episode.goals
    ]


def _episode_record(episode, index, settings, seed, status, error, progress, wall_time_s) -> dict[str, Any]:
    subtasks = progress["subtasks"]
    if status != "ok":
        partial = subtasks  # what had been measured stays visible for debugging
        subtasks = failed_subtasks(episode)
    totals = {
        name: (math.fsum if name == "cost_usd" else sum)(s.get(name, 0) for s in (progress["subtasks"]))
        for name in ("steps", "collisions", "vlm_calls", "invalid_answers", "vlm_errors", "input_tokens",
                     "output_tokens", "cost_usd", "path_length_m")
    }
    record = {
        "episode_id": episode.id,
        "index": index,
        "scene": episode.scene,
        "status": status,
        "error": error,
        "seed": seed,
        "code": code_digest(),
        "success": math.fsum(s["success"] for s in subtasks) / len(subtasks),
        "spl": math.fsum(s["spl"] for s in subtasks) / len(subtasks),
        "subtasks": subtasks,
        **totals,
        "wall_time_s": round(wall_time_s, 3),
    }
    if status != "ok":
        record["partial_subtasks"] = partial
        record["traceback"] = progress.get("traceback", "")
    return record
