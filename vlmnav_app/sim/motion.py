"""The agent's body and its collision-checked polar moves, with or without sliding.

A move turns in place by `theta`, then goes forward `r` metres in sub-steps of `substep_m`.
The first blocked sub-step is bisected down to `contact_tolerance_m`, so the agent stops
within a millimetre of contact (its centre `radius` from the obstacle). With sliding, the rest
of the motion keeps its component tangential to the obstacle (the contact normal is the
gradient of the clearance, i.e. the direction from the nearest obstacle point to the centre)
and continues along it, projecting again at every new contact (so it follows round obstacles);
at a corner the next contact leaves nothing tangential and the move ends. The distance
travelled counts the slides; the heading stays the one the agent turned to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from vlmnav_app.scenes.parts import Part
from vlmnav_app.types import Pose2D

from .footprint import Footprints


@dataclass(frozen=True)
class AgentConfig:
    """The agent's cylinder (the paper's: radius 0.17 m, height 1.5 m), standing on the floor.
    Every part that overlaps it blocks, however thin (a lamp's 3 cm base does); parts entirely
    above `height_m` do not. `ground_clearance_m` > 0 would let it pass over parts lower than
    that (off by default: physical, and the bundled scenes have such bases)."""

    radius_m: float = 0.17
    height_m: float = 1.5
    ground_clearance_m: float = 0.0
    substep_m: float = 0.01
    contact_tolerance_m: float = 0.0005
    max_slides: int = 200  # contacts per move; a curved obstacle makes one every ~1-2 cm


@dataclass(frozen=True)
class MoveResult:
    pose: Pose2D
    collided: bool
    distance_travelled: float  # metres actually covered, slides included
    contacts: tuple[tuple[float, float], ...] = ()  # agent centres where it touched something


def wrap_angle(angle: float) -> float:
    """Angle in (-pi, pi]."""
    wrapped = math.remainder(angle, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


class AgentBody:
    """Moves the agent's cylinder among the static parts of a scene."""

    def __init__(self, parts: Sequence[Part], config: AgentConfig | None = None):
        self.config = config or AgentConfig()
        c = self.config
        self.footprints = Footprints.from_parts(parts, z_min=c.ground_clearance_m, z_max=c.height_m)

    def clearance(self, x: float, y: float) -> float:
        """Free margin of the agent centred at (x, y): >= 0 means no overlap with anything."""
        margin, _ = self.footprints.clearance(np.array([[x, y]]), self.config.radius_m)
        return float(margin[0])

    def is_free(self, x: float, y: float) -> bool:
        return self.clearance(x, y) >= 0.0

    def move(self, pose: Pose2D, theta: float, r: float, allow_slide: bool = True) -> MoveResult:
        """Turn by `theta` (radians, + left), then go forward `r` metres, collision-checked."""
        yaw = wrap_angle(pose.yaw + theta)
        if r <= 0.0:
            return MoveResult(Pose2D(pose.x, pose.y, yaw), False, 0.0)
        start = np.array([pose.x, pose.y])
        direction = np.array([math.cos(yaw), math.sin(yaw)])
        local = self._local_footprints(start, r)
        # A start already overlapping something may move as long as it gets no deeper.
        allowed_margin = min(0.0, self._margins(local, start[None])[0][0])
        position, remaining, travelled = start, r, 0.0
        collided, contacts, stalls = False, [], 0
        for _ in range(self.config.max_slides + 1):
            covered = self._free_distance(local, position, direction, remaining, allowed_margin)
            position = position + covered * direction
            travelled += covered
            remaining -= covered
            if remaining <= self.config.contact_tolerance_m:
                break
            collided = True
            contacts.append((float(position[0]), float(position[1])))
            stalls = stalls + 1 if covered <= self.config.contact_tolerance_m else 0
            if not allow_slide or stalls >= 3:  # wedged: sliding makes no progress
                break
            direction, remaining = self._slide(local, position, direction, remaining)
            if remaining <= self.config.contact_tolerance_m:
                break
        return MoveResult(Pose2D(float(position[0]), float(position[1]), yaw), collided, travelled, tuple(contacts))

    # ------------------------------------------------------------------ internals
    def _local_footprints(self, start: np.ndarray, r: float) -> Footprints:
        return self.footprints.select(start - r, start + r, margin=self.config.radius_m + 0.05)

    def _margins(self, footprints: Footprints, points: np.ndarray):
        return footprints.clearance(points, self.config.radius_m)

    def _free_distance(self, footprints, position, direction, length, allowed_margin) -> float:
        """How far along `direction` (up to `length`) the agent gets before it would overlap."""
        step = self.config.substep_m
        n = max(1, math.ceil(length / step))
        distances = np.minimum(np.arange(1, n + 1) * step, length)
        margins, _ = self._margins(footprints, position + distances[:, None] * direction)
        blocked = np.nonzero(margins < allowed_margin)[0]
        if not len(blocked):
            return float(length)
        free = 0.0 if blocked[0] == 0 else float(distances[blocked[0] - 1])
        stuck = float(distances[blocked[0]])
        while stuck - free > self.config.contact_tolerance_m:  # bisect to the contact
            mid = (free + stuck) / 2
            margin, _ = self._margins(footprints, (position + mid * direction)[None])
            if margin[0] < allowed_margin:
                stuck = mid
            else:
                free = mid
        return free

    def _slide(self, footprints, position, direction, remaining):
        """The tangential part of the remaining motion at the contact."""
        probe = position + self.config.contact_tolerance_m * 2 * direction
        _, normal = self._margins(footprints, probe[None])
        normal = normal[0]
        motion = remaining * direction
        into = float(motion @ normal)
        if into >= 0.0:  # numerically not into the obstacle: nothing sensible to slide along
            return direction, 0.0
        tangential = motion - into * normal
        length = float(np.linalg.norm(tangential))
        if length <= 1e-9:
            return direction, 0.0
        return tangential / length, length
