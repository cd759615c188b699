"""VLMnav (the paper's method): navigability -> explored map -> proposer -> projection ->
prompt; a concurrent stop call; stop after two consecutive yes answers."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from vlmnav_app.types import Observation

from ..navigability import Navigability, compute_navigability
from ..proposer import InitialAction, ProposedMove, propose_moves
from ..termination import confirmation_directions, confirmation_length
from .arrows import ArrowAgent
from .base import Proposal


class VLMnavAgent(ArrowAgent):
    name = "vlmnav"

    def _build(self, obs: Observation, confirm: bool | None = None) -> Proposal:
        """confirm: the confirm phase's moves (None: as the stop counter says)."""
        timings: dict[str, float] = {}
        started = time.perf_counter()
        nav = compute_navigability(obs, self.settings.navigability, step=self.step_index)
        timings["navigability"] = (time.perf_counter() - started) * 1000.0

        started = time.perf_counter()
        patch = self.map.paint(obs.pose, nav.thetas[nav.usable], nav.r[nav.usable])
        timings["map"] = (time.perf_counter() - started) * 1000.0

        started = time.perf_counter()
        if self.stop_tracker.confirming if confirm is None else confirm:
            phase, moves = "confirm", self._confirmation_moves(obs, nav)
        else:
            phase, moves = "explore", propose_moves(self._initial_actions(obs, nav, patch), self.settings.proposer)
            stuck = self.settings.navigability.stuck_fallback
            if not moves and stuck is not None and nav.mode == "footprint":  # floor-seg stays depth-free
                nav = compute_navigability(obs, replace(self.settings.navigability, mode=stuck), step=self.step_index)
                moves = propose_moves(self._initial_actions(obs, nav, patch), self.settings.proposer)
        timings["proposer"] = (time.perf_counter() - started) * 1000.0
        return self._arrow_proposal(obs, moves, phase, nav, patch, timings, explored_known=phase == "explore")

    def _initial_actions(self, obs: Observation, nav: Navigability, patch) -> list[InitialAction]:
        """A_initial: usable directions, their free distances and exploration indicators."""
        usable = nav.usable
        thetas, r = nav.thetas[usable], nav.r[usable]
        unexplored = self.map.unexplored(obs.pose, thetas, r, patch)
        return [
            InitialAction(float(t), float(d), e, float(safe))
            for t, d, e, safe in zip(thetas, r, unexplored, nav.safe[usable])
        ]

    def _confirmation_moves(self, obs: Observation, nav: Navigability) -> list[ProposedMove]:
        """After a first stop yes: the fixed short moves (see termination.py)."""
        stop = self.settings.stop
        navigable = stop.after_first_yes == "fixed_navigable"
        moves = []
        for theta in confirmation_directions(obs.intrinsics.hfov_rad, stop):
            r_free, r_safe = free_distance_at(nav, theta, nav.r), free_distance_at(nav, theta, nav.safe)
            length = confirmation_length(r_free, stop, navigable, self.settings.proposer.clip_fraction)
            if length is not None and navigable:
                length = min(length, r_safe)
            if length is not None and length >= (stop.min_move_m if navigable else 0.0):
                moves.append(ProposedMove(theta, length, False, r_free))
        return moves


def free_distance_at(nav: Navigability, theta: float, values: np.ndarray) -> float:
    """`values` (r or r_safe) toward `theta`: the smaller of the two nearest usable directions'
    (NaN when no usable direction lies within two direction spacings)."""
    thetas, r = nav.thetas[nav.usable], values[nav.usable]
    if len(thetas) == 0:
        return math.nan
    spacing = (nav.thetas[-1] - nav.thetas[0]) / max(len(nav.thetas) - 1, 1)
    gaps = np.abs(thetas - theta)
    nearest = np.argsort(gaps)[:2]
    if gaps[nearest[0]] > 2 * spacing:
        return math.nan
    return float(r[nearest].min())
