"""Per-subtask counts: steps, collisions, VLM calls, invalid answers and steps, backend errors,
tokens, cost, image bytes, error kinds and model versions."""

from __future__ import annotations

from typing import Callable

from ..events import StepEvent
from .base import SubtaskStart


class Counter:
    """Sums one number per step (`amount(event)`); its value is the subtask's total."""

    def __init__(self, uuid: str, amount: Callable[[StepEvent], float]):
        self.uuid, self._amount = uuid, amount

    def reset(self, start: SubtaskStart) -> None:
        self._total: float = 0  # an int while every amount is (steps, calls); cost is a float

    def update(self, event: StepEvent) -> None:
        self._total += self._amount(event)

    def value(self):
        return self._total


def counters() -> list[Counter]:
    """The summed counts, in the order the records list them."""
    return [
        # Teleop moves (the console's free moves) are not actions of the method: they do not
        # use the step budget, and are counted apart.
        Counter("steps", lambda e: int(e.executed.chooser != "teleop")),
        Counter("teleop_moves", lambda e: int(e.executed.chooser == "teleop")),
        Counter("collisions", lambda e: int(e.outcome.collided)),
        Counter("vlm_calls", lambda e: e.usage.vlm_calls),
        Counter("invalid_answers", lambda e: e.usage.invalid_answers),  # see core/events.py
        Counter("invalid_steps", lambda e: int(e.usage.invalid_step)),
        Counter("vlm_errors", lambda e: e.usage.vlm_errors),
        Counter("input_tokens", lambda e: e.usage.input_tokens),
        Counter("output_tokens", lambda e: e.usage.output_tokens),
        Counter("cost_usd", lambda e: e.usage.cost_usd),
        Counter("image_bytes", lambda e: e.usage.image_bytes),
    ]


class ErrorKinds:
    """vlm_errors by kind (vlm.protocol.ERROR_KINDS), sorted by kind."""

    uuid = "vlm_error_kinds"

    def reset(self, start: SubtaskStart) -> None:
        self._kinds: dict[str, int] = {}

    def update(self, event: StepEvent) -> None:
        for kind, count in event.usage.vlm_error_kinds.items():
            self._kinds[kind] = self._kinds.get(kind, 0) + count

    def value(self) -> dict[str, int]:
        return dict(sorted(self._kinds.items()))


class Models:
    """The model versions the server reported, sorted."""

    uuid = "models"

    def reset(self, start: SubtaskStart) -> None:
        self._models: set[str] = set()

    def update(self, event: StepEvent) -> None:
        self._models.update(m for m in event.usage.models if m)

    def value(self) -> list[str]:
        return sorted(self._models)


class Stopped:
    """Whether the agent called stop at all (a stop outside the region is a failure, not a timeout)."""

    uuid = "stopped"

    def reset(self, start: SubtaskStart) -> None:
        self._stopped = False

    def update(self, event: StepEvent) -> None:
        self._stopped = self._stopped or event.stopped

    def value(self) -> bool:
        return self._stopped
