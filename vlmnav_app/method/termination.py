"""Termination (paper section 3.5): a separate stop call on the raw image each step; the episode
ends after `consecutive_yes` (2) yes answers in a row.

After the first yes ("confirming"), the next proposals offer only short moves near the current
pose, so the agent does not walk away from what it believes is the goal:
- "fixed_navigable" (default): the public code's 4 fixed directions (+-0.7 hfov/2, +-0.7 hfov/8),
  each min(1.5 m, 2/3 of the free distance) long and kept if at least `min_move_m`. The code's
  blind 1.5 m arrows ("fixed") walk into the object that is usually right in front at that
  moment; navigability keeps them collision-free. Explore bias is off either way (paper).
- A "no" (or an invalid stop answer) resets the count and the normal proposer returns.

The stop and action calls run concurrently (half a step's latency). The public code runs the
stop call first and, on a first yes, redraws the same step with the confirmation moves; with
`stop.first_yes_redraw` (default) so do we: a first yes that does not stop yet drops the
concurrent exploring answer and asks the action question again on the same view with the
confirmation moves (one more call, on first-yes steps only; agents/base.py `_first_yes_redraw`).
`first_yes_redraw=False` executes the exploring answer instead, so the confirmation moves come
from the NEXT step's proposal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .settings import StopSettings


@dataclass
class StopTracker:
    settings: StopSettings
    consecutive_yes: int = 0

    def reset(self) -> None:
        self.consecutive_yes = 0

    @property
    def confirming(self) -> bool:
        """After a first yes: the proposer offers only short moves."""
        return 0 < self.consecutive_yes < self.settings.consecutive_yes

    def would_stop(self, answer: bool | None) -> bool:
        """Whether `answer` (None = invalid, counted as no) would end the episode now."""
        return bool(answer) and self.consecutive_yes + 1 >= self.settings.consecutive_yes

    def update(self, answer: bool | None) -> bool:
        """Count one stop answer; True when the episode should end."""
        stop = self.would_stop(answer)
        self.consecutive_yes = self.consecutive_yes + 1 if answer else 0
        return stop


def confirmation_directions(hfov_rad: float, settings: StopSettings) -> list[float]:
    """The fixed directions offered after a first yes, left to right (radians, + = left)."""
    half = hfov_rad / 2.0
    angles = {round(sign * fraction * half, 12) for fraction in settings.direction_fractions for sign in (1.0, -1.0)}
    return sorted(angles, reverse=True)


def confirmation_length(r_free: float, settings: StopSettings, navigable: bool, clip_fraction: float) -> float | None:
    """Length of a confirmation move, or None when it is not offered."""
    if not navigable:
        return settings.move_m
    if not math.isfinite(r_free):
        return None
    length = min(settings.move_m, clip_fraction * r_free)
    return length if length >= settings.min_move_m else None
