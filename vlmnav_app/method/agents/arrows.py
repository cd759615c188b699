"""Arrow agents (VLMnav and "w/o nav"): moves -> drawable, numbered candidates -> annotated image
and prompts. Only drawable moves get numbers, so every number in the prompt is on the image."""

from __future__ import annotations

import time
from typing import Sequence

import numpy as np

from vlmnav_app.types import Observation

from .. import geometry, projection, prompts
from ..explored_map import MapPatch
from ..navigability import Navigability
from ..proposer import Candidate, ProposedMove, side_turn_candidates, side_turns_offered, turn_around_candidate, turn_around_offered
from .base import BaseAgent, Proposal


class ArrowAgent(BaseAgent):
    def _build(self, obs: Observation, confirm: bool | None = None) -> Proposal:  # pragma: no cover - abstract
        raise NotImplementedError

    def _confirmation_proposal(self, obs: Observation) -> Proposal | None:
        return self._build(obs, confirm=True)

    def _arrow_proposal(
        self,
        obs: Observation,
        moves: Sequence[ProposedMove],
        phase: str,
        nav: Navigability | None,
        patch: MapPatch | None,
        timings: dict[str, float],
        explored_known: bool,
    ) -> Proposal:
        started = time.perf_counter()
        settings = self.settings
        k = obs.intrinsics
        thetas = [m.theta for m in moves]
        rs = [m.r for m in moves]
        pixels, in_front = projection.endpoint_pixels(obs.pose, thetas, rs, k, obs.cam_to_world)
        shown = projection.drawable(pixels, in_front, k.width, k.height, settings.projection)
        endpoints = geometry.polar_to_world(obs.pose, np.asarray(thetas, float), np.asarray(rs, float)) if moves else np.zeros((0, 2))
        candidates: list[Candidate] = []
        for index in np.flatnonzero(shown).tolist():  # Python ints: moves is a Sequence
            move = moves[index]
            candidates.append(
                Candidate(
                    number=len(candidates) + 1,
                    kind="move",
                    theta=float(move.theta),
                    r=float(move.r),
                    explored=(not move.unexplored) if explored_known else None,
                    pixel=(float(pixels[index, 0]), float(pixels[index, 1])),
                    endpoint=(float(endpoints[index, 0]), float(endpoints[index, 1])),
                    r_free=float(move.r_free),
                )
            )
        policy = settings.proposer
        if turn_around_offered(policy.turn_around, self._steps_since_turn_around(), bool(candidates), policy.turn_around_cooldown):
            candidates.append(turn_around_candidate())
        moves_offered = sum(c.kind == "move" for c in candidates)
        if side_turns_offered(policy, moves_offered > 0, self.last_action_turned_in_place):
            candidates.extend(side_turn_candidates(moves_offered + 1, policy))
        foot = geometry.foot_pixel(obs.pose, k, obs.cam_to_world)

        def redraw(chosen: int | None) -> np.ndarray:
            return projection.annotate(obs.rgb, candidates, foot, settings.projection, chosen)

        annotated = redraw(None)
        timings["projection"] = (time.perf_counter() - started) * 1000.0

        started = time.perf_counter()
        history_images, history_roles, history_text = self._history_inputs()
        goal_images, goal_roles = self._goal_inputs()
        layout = self._layout(len(history_images), goal_images)
        move_numbers = [c.number for c in candidates if c.kind == "move"]
        has_turn = any(c.kind == "turn_around" for c in candidates)
        side_turns = [(c.number, c.theta) for c in candidates if c.kind == "side_turn"]
        action_prompt = prompts.action_prompt(
            self._require_goal(),
            move_numbers,
            has_turn,
            chain_of_thought=settings.prompt.chain_of_thought,
            layout=layout,
            history=history_text,
            side_turns=side_turns,
        )
        stop_prompt, stop_images, stop_roles = self._stop_inputs(obs)
        timings["prompts"] = (time.perf_counter() - started) * 1000.0

        record = self._new_record(obs, phase, candidates, nav, timings)
        return Proposal(
            step=self.step_index,
            method=self.name,
            obs=obs,
            goal=self._require_goal(),
            phase=phase,
            candidates=tuple(candidates),
            system_prompt=prompts.SYSTEM,
            action_prompt=action_prompt,
            action_images=(*history_images, annotated, *goal_images),
            action_image_roles=(*history_roles, "current-annotated", *goal_roles),
            stop_prompt=stop_prompt,
            stop_images=stop_images,
            stop_image_roles=stop_roles,
            annotated=annotated,
            foot_pixel=foot,
            record=record,
            navigability=nav,
            map_patch=patch,
            timings_ms=timings,
            _redraw=redraw,
            _map=self.map if nav is not None else None,
        )
