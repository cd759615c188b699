"""Episodes in flight in one process take turns at the CPU (`evaluation/cpu_turns.py`): one
turn at a time, handed over in the order the threads asked, and given up while the model is
asked - which the core's stepper does around the VLM's decision and nowhere else."""

import threading
import time

import pytest

from vlmnav_app.core.build import build_episode
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.core.stepper import EpisodeStepper
from vlmnav_app.evaluation.cpu_turns import CpuTurns
from vlmnav_app.types import Goal


def _start(target, *args) -> threading.Thread:
    thread = threading.Thread(target=target, args=args, daemon=True)
    thread.start()
    return thread


def _wait_until(condition, timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.001)


def test_one_turn_at_a_time_handed_over_first_come_first_served():
    turns, order, inside, most = CpuTurns(), [], [0], [0]
    lock = threading.Lock()

    def work(name: str) -> None:
        with turns.turn():
            with lock:
                inside[0] += 1
                most[0] = max(most[0], inside[0])
                order.append(name)
            time.sleep(0.005)  # sleeping lets go of the GIL: only the turn keeps others out
            with lock:
                inside[0] -= 1

    threads = []
    with turns.turn():  # hold the turn while the threads queue, one after another
        for index in range(8):
            threads.append(_start(work, f"t{index}"))
            _wait_until(lambda: turns.waiting == index + 1)
    for thread in threads:
        thread.join(timeout=10)
    assert most[0] == 1
    assert order == [f"t{index}" for index in range(8)]  # the order they asked in


def test_away_lets_the_next_in_and_queues_again_behind_it():
    turns, events = CpuTurns(), []
    asked, answer = threading.Event(), threading.Event()

    def episode() -> None:
        with turns.turn():
            events.append("a works")
            with turns.away():  # the model is being asked
                asked.set()
                answer.wait(timeout=10)
            events.append("a works again")

    def other() -> None:
        with turns.turn():
            events.append("b works")
            answer.set()  # the answer arrives while b holds the turn: a waits for it
            time.sleep(0.02)
            events.append("b done")

    a = _start(episode)
    assert asked.wait(timeout=10)
    b = _start(other)
    a.join(timeout=10)
    b.join(timeout=10)
    assert events == ["a works", "b works", "b done", "a works again"]
    assert turns.waiting == 0 and turns.held is False


@pytest.mark.slow
def test_the_stepper_waits_for_the_model_inside_waiting_and_works_outside_it():
    """A real world, agent and backend: every call of the backend happens inside `waiting`
    (where eval gives its turn up), every render and proposal outside it."""
    parts = build_episode(EpisodeSettings(method="vlmnav", vlm="oracle", width=128, height=72), "compact_flat", seed=3)
    state = {"waiting": False, "calls": 0, "renders": 0, "proposals": 0, "bad": []}

    class Waiting:
        def __enter__(self):
            state["waiting"] = True

        def __exit__(self, *exc):
            state["waiting"] = False

    def watched(obj, name, count, inside):
        original = getattr(obj, name)

        def call(*args, **kwargs):
            state[count] += 1
            if state["waiting"] != inside:
                state["bad"].append(name)
            return original(*args, **kwargs)

        setattr(obj, name, call)

    watched(parts.backend, "generate", "calls", True)
    watched(parts.env.world, "render", "renders", False)
    watched(parts.agent, "propose", "proposals", False)
    try:
        stepper = EpisodeStepper(parts.env, parts.agent, parts.backend, max_steps=4, waiting=Waiting)
        stepper.reset(Goal(kind="object", text="bed", category="bed"), seed=3)
        while not stepper.done:
            stepper.step()
    finally:
        parts.close()
    assert state["calls"] >= 2 and state["renders"] >= 2 and state["proposals"] >= 2
    assert state["bad"] == []
