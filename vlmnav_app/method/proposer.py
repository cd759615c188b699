"""The action proposer (paper section 3.2): A_initial -> A_final, and the numbered candidates.

A_final is built in this order (`propose_moves`):
1. every action is clipped, r <- min(2/3 r, r_max, r_safe) (r_safe: the body-aware free
   distance of "footprint" navigability, else r); actions of `min_length` or less are dropped;
2. unexplored actions (all of them count as explored when `explore_bias` is off), in order of
   their free distance before clipping, longest first (ties: the straighter first), as the code;
   each kept only if at least theta_delta (18.8 deg) from every one kept;
3. explored actions in the same order, each kept only if at least theta_Delta (83.4 deg) from
   every explored one kept and theta_delta from every unexplored one kept (ours; the paper's
   theta_Delta from every one: `explored_Delta_from_unexplored`); when no unexplored action was
   kept, their spacing is `all_explored_spacing_deg` (18.8 deg; the code's min_angle is 20.85)
   instead of theta_Delta;
4. sorted left to right (largest theta first) and numbered 1..n after projection (only drawable
   ones get numbers, see agents/base.py).

Fixed against the public code: every spacing is compared in radians against angles converted
once from `_deg` settings (the code divides 131 deg by 360 and uses it as radians), and the
explored pass compares against the angles really kept (the code records a stale angle, so
explored arrows could cluster 3 deg apart).

Turn-around (action 0, rotate pi in place), policy "cooldown" (default): offered unless the agent
turned around within the last `turn_around_cooldown - 1` steps, and always when no move is
left. Why: the paper credits turn-around for quick room exits, which "only when stuck" (its text)
gives up, while offering it every step lets a model oscillate (turn, turn back); the code's
cooldown prevents that, and being stuck must never leave the model without a valid option.

Side turns (ours, `side_turns`): when no move is offered and the previous action already turned
in place, two more actions rotate +-side_turn_deg (90) in place, numbered after the moves (left
first). Turn-around alone cannot leave a pose boxed in on both facings (the space beside and just
in front of the body is unseen, so a wall behind and a wall ahead leave no move either way): the
agent flipped 180 deg back and forth until the step limit. A quarter turn shows the two facings
it never saw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Sequence

from vlmnav_app.types import PolarAction

from .settings import ProposerSettings, TurnAroundPolicy

CandidateKind = Literal["move", "turn_around", "side_turn"]
TURN_AROUND_NUMBER = 0


@dataclass(frozen=True)
class InitialAction:
    """One element of A_initial: a free direction, its free distance, and e_i."""

    theta: float
    r: float
    unexplored: bool = False
    r_safe: float | None = None  # how far the body can go; None: r


@dataclass(frozen=True)
class ProposedMove:
    """One element of A_final: theta, the clipped length, and whether it was unexplored."""

    theta: float
    r: float
    unexplored: bool
    r_free: float  # the unclipped free distance it came from


def clip_length(r: float, settings: ProposerSettings, r_safe: float | None = None) -> float:
    length = min(settings.clip_fraction * r, settings.r_max)
    return length if r_safe is None else min(length, r_safe)


def angular_gap(a: float, b: float) -> float:
    """Smallest absolute difference between two angles (radians)."""
    return abs(math.remainder(a - b, 2.0 * math.pi))


def propose_moves(initial: Sequence[InitialAction], settings: ProposerSettings) -> list[ProposedMove]:
    """A_initial -> A_final, sorted left to right (theta descending)."""
    clipped = [
        ProposedMove(a.theta, clip_length(a.r, settings, a.r_safe), a.unexplored and settings.explore_bias, a.r)
        for a in initial
        if math.isfinite(a.r)
    ]
    clipped = [m for m in clipped if m.r > settings.min_length]
    unexplored = [m for m in clipped if m.unexplored]
    explored = [m for m in clipped if not m.unexplored]
    chosen = _greedy_spaced(unexplored, [], settings.theta_delta_rad)
    explored_spacing = settings.theta_Delta_rad
    if not chosen and settings.all_explored_uses_delta:
        explored_spacing = settings.all_explored_spacing_rad
    from_unexplored = explored_spacing if settings.explored_Delta_from_unexplored else settings.theta_delta_rad
    chosen = _greedy_spaced(explored, chosen, explored_spacing, from_unexplored)
    return sorted(chosen, key=lambda m: -m.theta)


def _greedy_spaced(
    pool: Sequence[ProposedMove], kept: list[ProposedMove], spacing: float, from_unexplored: float | None = None
) -> list[ProposedMove]:
    """Add moves from `pool`, longest free distance first (as the code, before clipping; ties:
    straighter first), when at least `spacing` away from every move already kept
    (`from_unexplored` from the kept unexplored ones, when given)."""
    kept = list(kept)
    for move in sorted(pool, key=lambda m: (-m.r_free, abs(m.theta))):
        if all(
            angular_gap(move.theta, other.theta) >= (from_unexplored if other.unexplored and from_unexplored is not None else spacing) - 1e-9
            for other in kept
        ):
            kept.append(move)
    return kept


def turn_around_offered(
    policy: TurnAroundPolicy, steps_since_turn_around: int | None, has_moves: bool, cooldown: int
) -> bool:
    """Whether action 0 is offered this step (see the module docstring)."""
    if policy == "never":
        return False
    if policy == "always" or not has_moves:
        return True
    if policy == "when_stuck":
        return False
    return steps_since_turn_around is None or steps_since_turn_around >= cooldown


def side_turns_offered(settings: ProposerSettings, has_moves: bool, last_action_turned_in_place: bool) -> bool:
    """Whether the two side turns are offered this step (see the module docstring)."""
    return settings.side_turns and not has_moves and last_action_turned_in_place


@dataclass(frozen=True)
class Candidate:
    """One numbered option as offered to the model (and drawn on the image).

    kind "move": turn by theta then move r; "turn_around": rotate pi in place; "side_turn":
    rotate theta (+-side_turn_deg, + = left) in place. pixel is the
    drawn endpoint (None for turn-around and for text-only options), endpoint the world (x, y)
    where the move ends, explored the exploration indicator (None when not computed).
    """

    number: int
    kind: CandidateKind
    theta: float
    r: float
    explored: bool | None = None
    pixel: tuple[float, float] | None = None
    endpoint: tuple[float, float] | None = None
    label: str = ""
    r_free: float | None = None

    def action(self) -> PolarAction:
        if self.kind == "turn_around":
            return PolarAction.turn(math.pi)
        if self.kind == "side_turn":
            return PolarAction.turn(self.theta)
        return PolarAction(theta=self.theta, r=self.r)

    @property
    def turns_in_place(self) -> bool:
        return self.kind in ("turn_around", "side_turn")

    def to_json(self) -> dict:
        return {
            "number": self.number,
            "kind": self.kind,
            "theta": self.theta,
            "theta_deg": math.degrees(self.theta),
            "r": self.r,
            "r_free": self.r_free,
            "explored": self.explored,
            "pixel": list(self.pixel) if self.pixel is not None else None,
            "endpoint": list(self.endpoint) if self.endpoint is not None else None,
            "label": self.label,
        }


def turn_around_candidate(label: str = "turn around") -> Candidate:
    return Candidate(TURN_AROUND_NUMBER, "turn_around", math.pi, 0.0, label=label)


def side_turn_candidates(first_number: int, settings: ProposerSettings) -> list[Candidate]:
    """Turn left, then turn right, by side_turn_deg in place, numbered from `first_number`."""
    angle = settings.side_turn_rad
    return [
        Candidate(first_number, "side_turn", angle, 0.0, label="turn left"),
        Candidate(first_number + 1, "side_turn", -angle, 0.0, label="turn right"),
    ]
