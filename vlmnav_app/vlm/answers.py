"""The answer formats offline policies write: the same dict a VLM is asked to end with, so their
answers go through the method's parser exactly like a model's (one code path for both)."""

from __future__ import annotations

from typing import Sequence


def action_answer(number: int) -> str:
    return f"{{'action': {number}}}"


def stop_answer(done: bool) -> str:
    return f"{{'done': {1 if done else 0}}}"


def pivot_answer(labels: Sequence[int]) -> str:
    return f"{{'points': [{', '.join(str(label) for label in labels)}]}}"


def describe_numbers(numbers: Sequence[int]) -> str:
    """(1, 2, 3, 4) -> "1-4"; (0, 1, 3) -> "0, 1, 3"."""
    ordered = sorted(numbers)
    if len(ordered) > 2 and ordered == list(range(ordered[0], ordered[-1] + 1)):
        return f"{ordered[0]}-{ordered[-1]}"
    return ", ".join(str(n) for n in ordered)
