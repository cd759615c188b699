"""The "Prompt only" baseline: the raw image, and the actions described in text - 0 turn around,
1 turn left (50.4 deg) and move 1.7 m, 2 move forward 1.7 m, 3 turn right and move 1.7 m (the
public code's +-0.28 pi). Turn-around: `static.prompt_only_turn_around`, default "always" (the
public code lists it every step; VLMnav's cooldown is ours)."""

from __future__ import annotations

import math
import time

from vlmnav_app.types import Observation

from .. import geometry, prompts
from ..proposer import Candidate, turn_around_candidate, turn_around_offered
from .base import BaseAgent, Proposal


class PromptOnlyAgent(BaseAgent):
    name = "prompt_only"

    def _build(self, obs: Observation) -> Proposal:
        started = time.perf_counter()
        static = self.settings.static
        candidates: list[Candidate] = []
        for angle_deg in sorted(static.prompt_only_angles_deg, reverse=True):
            theta = math.radians(angle_deg)
            x, y = geometry.polar_to_world(obs.pose, theta, static.length_m)
            number = len(candidates) + 1
            label = prompts.text_option(number, theta, static.length_m)
            candidates.append(Candidate(number, "move", theta, static.length_m, endpoint=(float(x), float(y)), label=label))
        policy = self.settings.proposer
        if turn_around_offered(static.prompt_only_turn_around, self._steps_since_turn_around(), True, policy.turn_around_cooldown):
            candidates.insert(0, turn_around_candidate(prompts.text_option(0, math.pi, 0.0, turn_around=True)))

        history_images, history_roles, history_text = self._history_inputs()
        goal_images, goal_roles = self._goal_inputs()
        layout = self._layout(len(history_images), goal_images)
        action_prompt = prompts.text_actions_prompt(
            self._require_goal(),
            [c.label for c in candidates],
            [c.number for c in candidates],
            chain_of_thought=self.settings.prompt.chain_of_thought,
            layout=layout,
            history=history_text,
        )
        stop_prompt, stop_images, stop_roles = self._stop_inputs(obs)
        timings = {"prompts": (time.perf_counter() - started) * 1000.0}
        phase = "confirm" if self.stop_tracker.confirming else "explore"
        return Proposal(
            step=self.step_index,
            method=self.name,
            obs=obs,
            goal=self._require_goal(),
            phase=phase,
            candidates=tuple(candidates),
            system_prompt=prompts.SYSTEM,
            action_prompt=action_prompt,
            action_images=(*history_images, obs.rgb, *goal_images),
            action_image_roles=(*history_roles, "current-raw", *goal_roles),
            stop_prompt=stop_prompt,
            stop_images=stop_images,
            stop_image_roles=stop_roles,
            annotated=obs.rgb,
            foot_pixel=geometry.foot_pixel(obs.pose, obs.intrinsics, obs.cam_to_world),
            record=self._new_record(obs, phase, candidates, None, timings),
            timings_ms=timings,
        )
