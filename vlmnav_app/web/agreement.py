"""How often the human and the VLM chose the same action, and how far apart their choices were.

Used live (the console's agreement panel) and offline (`vlmnav-app report`), on the same
decision dictionaries the recorder writes (see docs/CONSOLE.md, "Recording format").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping


def angle_difference_deg(theta_a: float, theta_b: float) -> float:
    """Absolute difference of two headings, wrapped to [0, 180] degrees."""
    delta = (theta_a - theta_b + math.pi) % (2.0 * math.pi) - math.pi
    return abs(math.degrees(delta))


def choice_theta(decision: Mapping, number: int | None) -> float | None:
    """The turn angle (radians) of candidate `number` in a recorded decision, if it exists."""
    if number is None:
        return None
    for candidate in decision.get("candidates", ()):
        if candidate.get("number") == number:
            return float(candidate["theta"])
    return None


@dataclass
class AgreementTally:
    """Running top-1 agreement and mean angular difference over decisions.

    A decision whose VLM answer was unusable (no valid number) counts as a disagreement and
    has no angular difference.
    """

    decisions: int = 0
    agreed: int = 0
    angle_sum_deg: float = 0.0
    angle_count: int = 0
    confusion: dict[tuple[str, str], int] = field(default_factory=dict)

    def add(self, decision: Mapping) -> None:
        vlm, human = decision.get("vlm_choice"), decision.get("human_choice")
        self.decisions += 1
        self.agreed += int(bool(decision.get("agreed", vlm is not None and vlm == human)))
        angle = decision.get("angle_difference_deg")
        if angle is not None:
            self.angle_sum_deg += float(angle)
            self.angle_count += 1
        key = (_label(vlm), _label(human))
        self.confusion[key] = self.confusion.get(key, 0) + 1

    def extend(self, decisions: Iterable[Mapping]) -> "AgreementTally":
        for decision in decisions:
            self.add(decision)
        return self

    @property
    def top1(self) -> float | None:
        return self.agreed / self.decisions if self.decisions else None

    @property
    def mean_angle_deg(self) -> float | None:
        return self.angle_sum_deg / self.angle_count if self.angle_count else None

    def summary_line(self) -> str:
        if not self.decisions:
            return "no decisions recorded yet"
        angle, top1 = self.mean_angle_deg, self.top1
        assert top1 is not None  # there are decisions
        angle_text = f"{angle:.1f} deg" if angle is not None else "n/a"
        return (
            f"top-1 agreement {self.agreed}/{self.decisions} ({100 * top1:.0f}%), "
            f"mean angular difference {angle_text}"
        )


def _label(choice: int | None) -> str:
    """Confusion-table label: the number, "stop" (-1) or "none" (no usable answer)."""
    if choice is None:
        return "none"
    return "stop" if choice == -1 else str(choice)
