"""Success and SPL on hand-made trajectories: the rules of docs/EVALUATION.md, case by case."""

import math

import pytest

from vlmnav_app.core.events import ExecutedAction, Outcome, StepEvent, Usage
from vlmnav_app.core.measures import MeasureSet, SubtaskStart, spl
from vlmnav_app.types import Pose2D


def step(index, pose, stopped, in_region, distance_travelled=0.0, collided=False, vlm_calls=0) -> StepEvent:
    """The stepper's event for a hand-made step (only what the measures read is varied)."""
    return StepEvent(
        subtask=0, index=index, goal_kind="object", pose_seen=pose, proposal=None, decision=None,
        executed=ExecutedAction(0.0, 0.0 if stopped else distance_travelled, stopped, None, "vlm"),
        outcome=Outcome(pose_before=pose, pose=pose, collided=collided, distance_travelled_m=distance_travelled,
                        in_region=in_region, distance_to_goal_m=None),
        usage=Usage(vlm_calls=vlm_calls), wall_time_s=0.0,
    )

GOAL = (5.0, 0.0)
RADIUS = 1.0  # the success region: a disc of 1 m around GOAL in these hand-made cases


def in_region(x: float, y: float) -> bool:
    return math.hypot(x - GOAL[0], y - GOAL[1]) <= RADIUS


def run(xs: list[float], stop_at: int | None, max_steps: int = 40, slide_extra: float = 0.0) -> dict:
    """Walk along y = 0 through `xs` (one step each), calling stop on step `stop_at`."""
    measures = MeasureSet()
    measures.reset(SubtaskStart(start=Pose2D(0.0, 0.0, 0.0), shortest_path_m=4.0, max_steps=max_steps, goal_kind="object"))
    previous = 0.0
    for index, x in enumerate(xs):
        stopped = index == stop_at
        if stopped:
            x = previous  # a stop step does not move
        measures.update(
            step(
                index=index,
                pose=Pose2D(x, 0.0, 0.0),
                stopped=stopped,
                in_region=in_region(x, 0.0),
                distance_travelled=abs(x - previous) + (slide_extra if not stopped else 0.0),
                collided=slide_extra > 0 and not stopped,
                vlm_calls=2,
            )
        )
        previous = x
        if stopped:
            break
    return measures.values()


def test_stop_inside_the_region_succeeds_with_spl_from_the_path():
    values = run([2.0, 4.5, 4.5], stop_at=2)
    assert values["success"] == 1.0
    assert values["path_length_m"] == pytest.approx(4.5)
    assert values["spl"] == pytest.approx(4.0 / 4.5)
    assert values["steps"] == 3 and values["vlm_calls"] == 6 and values["stopped"]


def test_stop_just_outside_the_region_fails():
    values = run([2.0, 3.99, 3.99], stop_at=2)  # 1.01 m from the goal
    assert values["success"] == 0.0
    assert values["spl"] == 0.0
    assert values["stopped"]


def test_passing_through_the_region_without_stopping_fails():
    values = run([2.0, 4.5, 5.5, 7.0, 7.0], stop_at=4)
    assert values["success"] == 0.0


def test_reaching_the_region_at_the_step_limit_without_a_stop_fails():
    xs = [0.1 * (i + 1) for i in range(39)] + [4.5]  # step 40 ends inside the region
    values = run(xs, stop_at=None, max_steps=40)
    assert in_region(xs[-1], 0.0)
    assert values["success"] == 0.0 and not values["stopped"] and values["steps"] == 40


def test_a_stop_after_the_budget_earns_nothing():
    values = run([4.5, 4.5], stop_at=1, max_steps=1)
    assert values["success"] == 0.0


def test_only_the_first_stop_counts():
    measures = MeasureSet()
    measures.reset(SubtaskStart(Pose2D(0, 0, 0), 4.0, 40, "object"))
    measures.update(step(0, Pose2D(3.0, 0, 0), stopped=True, in_region=False, distance_travelled=3.0))
    measures.update(step(1, Pose2D(4.5, 0, 0), stopped=True, in_region=True, distance_travelled=1.5))
    values = measures.values()
    assert values["success"] == 0.0 and values["path_length_m"] == pytest.approx(3.0)


def test_slides_count_in_the_path_length():
    values = run([2.0, 4.5, 4.5], stop_at=2, slide_extra=0.5)
    assert values["path_length_m"] == pytest.approx(5.5)
    assert values["spl"] == pytest.approx(4.0 / 5.5)
    assert values["collisions"] == 2


@pytest.mark.parametrize(
    "success, shortest, path, expected",
    [
        (1.0, 4.0, 8.0, 0.5),  # twice the shortest path
        (1.0, 4.0, 4.0, 1.0),  # the shortest path exactly
        (1.0, 4.0, 3.0, 1.0),  # shorter than l (discretisation): capped at 1
        (0.0, 4.0, 4.0, 0.0),  # no success, no SPL
        (1.0, 0.0, 0.0, 1.0),  # started inside the region and stopped at once
        (1.0, 0.0, 2.0, 0.0),  # started inside, wandered, came back
        (1.0, math.inf, 3.0, 0.0),  # no reachable region
    ],
)
def test_spl_formula(success, shortest, path, expected):
    assert spl(success, shortest, path) == pytest.approx(expected)
