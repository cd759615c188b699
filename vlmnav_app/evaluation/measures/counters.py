"""Per-subtask counts: steps, collisions, VLM calls, invalid answers, backend errors, tokens, cost."""

from __future__ import annotations

from .base import StepEvent, SubtaskStart


class _Sum:
    """Sums one StepEvent field (or counts steps where it is true)."""

    uuid = ""
    field = ""

    def reset(self, start: SubtaskStart) -> None:
        self._total = 0

    def update(self, event: StepEvent) -> None:
        self._total += getattr(event, self.field) if self.field else 1

    def value(self):
        return self._total


class Steps(_Sum):
    uuid, field = "steps", ""


class Collisions(_Sum):
    uuid, field = "collisions", "collided"


class VLMCalls(_Sum):
    uuid, field = "vlm_calls", "vlm_calls"


class InvalidAnswers(_Sum):
    uuid, field = "invalid_answers", "invalid_answers"


class VLMErrors(_Sum):
    uuid, field = "vlm_errors", "vlm_errors"


class InputTokens(_Sum):
    uuid, field = "input_tokens", "input_tokens"


class OutputTokens(_Sum):
    uuid, field = "output_tokens", "output_tokens"


class Cost(_Sum):
    uuid, field = "cost_usd", "cost_usd"


class Stopped:
    """Whether the agent called stop at all (a stop outside the region is a failure, not a timeout)."""

    uuid = "stopped"

    def reset(self, start: SubtaskStart) -> None:
        self._stopped = False

    def update(self, event: StepEvent) -> None:
        self._stopped = self._stopped or event.stopped

    def value(self) -> bool:
        return self._stopped
