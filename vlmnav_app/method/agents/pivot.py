"""The PIVOT baseline (Nasiriany et al. 2024) as the VLMnav paper runs it.

Per step: sample pixels from a Gaussian in image space (mean at the image centre, std W/4 and
H/4), draw them as numbered arrows from the bottom centre, and ask `parallel_calls` (3) calls
for the best `picks[i]` labels; refit the Gaussian to the union of the picked pixels; repeat for
3 iterations of 8, 6, 4 samples picking 4, 3, 2. The action is a fixed 1.7 m move toward the
bearing of the final iteration's most-voted pixel. No depth, no turn-around. 9 action calls plus
the stop call (run alongside the first iteration) per step.

If the last iteration yields no valid label, the agent moves toward the current Gaussian mean
("fallback:pivot_mean", number 0 in the record).
"""

from __future__ import annotations

import time
from collections import Counter

import numpy as np

from vlmnav_app.types import Observation
from vlmnav_app.vlm.protocol import CallContext

from .. import geometry, projection, prompts
from ..parsing import ParseResult, parse_labels
from ..proposer import Candidate
from .base import BaseAgent, Decision, Proposal, _copy_record
from .calls import call_pool

MEAN_NUMBER = 0


def _sampled_pixel(candidate: Candidate) -> tuple[float, float]:
    """A PIVOT candidate's pixel: every one is a sampled pixel (`_candidate`)."""
    assert candidate.pixel is not None
    return candidate.pixel


class PivotAgent(BaseAgent):
    name = "pivot"

    # ------------------------------------------------------------------ sampling and drawing

    def _rng(self, iteration: int) -> np.random.Generator:
        return np.random.default_rng([self.settings.pivot.seed, self.step_index, iteration])

    def _sample(self, obs: Observation, mean: np.ndarray, std: np.ndarray, count: int, iteration: int) -> tuple[Candidate, ...]:
        """`count` labelled pixels drawn from N(mean, std), kept inside the drawable area."""
        k, border = obs.intrinsics, self.settings.projection.border_fraction
        low = np.array([border * k.width, border * k.height])
        high = np.array([(1 - border) * k.width - 1, (1 - border) * k.height - 1])
        rng = self._rng(iteration)
        pixels = []
        for _ in range(count):
            for _attempt in range(20):
                pixel = rng.normal(mean, std)
                if np.all(pixel >= low) and np.all(pixel <= high):
                    break
            pixels.append(np.clip(pixel, low, high))
        return tuple(self._candidate(obs, label, pixel) for label, pixel in enumerate(pixels, start=1))

    def _candidate(self, obs: Observation, number: int, pixel) -> Candidate:
        theta = geometry.pixel_bearing((float(pixel[0]), float(pixel[1])), obs.pose, obs.intrinsics, obs.cam_to_world)
        r = self.settings.pivot.r
        x, y = geometry.polar_to_world(obs.pose, theta, r)
        label = "distribution mean" if number == MEAN_NUMBER else ""
        return Candidate(number, "move", theta, r, pixel=(float(pixel[0]), float(pixel[1])), endpoint=(float(x), float(y)), label=label)

    def _draw(self, obs: Observation, candidates, chosen: int | None = None) -> np.ndarray:
        k = obs.intrinsics
        start = (k.width / 2.0, k.height - 1.0)
        labelled = [(c.number, c.pixel) for c in candidates]
        return projection.annotate_points(obs.rgb, labelled, start, self.settings.projection, chosen)

    def _prompt(self, candidates, pick: int) -> tuple[str, list[np.ndarray], list[str]]:
        goal_images, goal_roles = self._goal_inputs()
        layout = self._layout(0, goal_images)
        return prompts.pivot_prompt(self._require_goal(), [c.number for c in candidates], pick, layout), goal_images, goal_roles

    # ------------------------------------------------------------------ contract

    def _build(self, obs: Observation) -> Proposal:
        started = time.perf_counter()
        k, pivot = obs.intrinsics, self.settings.pivot
        mean = np.array([k.width / 2.0, k.height / 2.0])
        std = np.array([pivot.std_fraction[0] * k.width, pivot.std_fraction[1] * k.height])
        candidates = self._sample(obs, mean, std, pivot.samples[0], 0)
        annotated = self._draw(obs, candidates)
        prompt, goal_images, goal_roles = self._prompt(candidates, pivot.picks[0])
        stop_prompt, stop_images, stop_roles = self._stop_inputs(obs)
        timings = {"projection": (time.perf_counter() - started) * 1000.0}
        return Proposal(
            step=self.step_index,
            method=self.name,
            obs=obs,
            goal=self._require_goal(),
            phase="confirm" if self.stop_tracker.confirming else "explore",
            candidates=candidates,
            system_prompt=prompts.SYSTEM,
            action_prompt=prompt,
            action_images=(annotated, *goal_images),
            action_image_roles=("current-annotated", *goal_roles),
            stop_prompt=stop_prompt,
            stop_images=stop_images,
            stop_image_roles=stop_roles,
            annotated=annotated,
            foot_pixel=np.array([k.width / 2.0, k.height - 1.0]),
            record=self._new_record(obs, "explore", candidates, None, timings),
            timings_ms=timings,
            extra={"mean": mean, "std": std},
            _redraw=lambda chosen: self._draw(obs, candidates, chosen),
        )

    def decide(self, proposal: Proposal) -> Decision:
        started = time.perf_counter()
        pivot, obs = self.settings.pivot, proposal.obs
        record = _copy_record(proposal.record)
        mean, std = proposal.extra["mean"].copy(), proposal.extra["std"].copy()
        candidates, image, prompt = proposal.candidates, proposal.annotated, proposal.action_prompt
        goal_images, goal_roles = self._goal_inputs()
        iterations: list[dict] = []
        votes: Counter[int] = Counter()
        last_parsed: list[ParseResult] = []
        pool = call_pool()
        stop_future = pool.submit(self._call, proposal.stop_images, proposal.stop_prompt, "", proposal.stop_context())
        for iteration in range(pivot.iterations):
            pick = pivot.picks[iteration]
            if iteration > 0:
                candidates = self._sample(obs, mean, std, pivot.samples[iteration], iteration)
                image = self._draw(obs, candidates)
                prompt, _, _ = self._prompt(candidates, pick)
            images = (image, *goal_images)
            context = CallContext(
                kind="pivot",
                valid_actions=tuple(c.number for c in candidates),
                endpoints={c.number: c.endpoint for c in candidates},
                pose=obs.pose.as_tuple(),
                pick=pick,
            )
            futures = [pool.submit(self._call, images, prompt, prompts.SYSTEM, context) for _ in range(pivot.parallel_calls)]
            responses = [future.result() for future in futures]
            last_parsed, votes = [], Counter()
            for response in responses:
                parsed = self._parse_labels(response, context.valid_actions, pick)
                last_parsed.append(parsed)
                record.add_call(self._call_record("pivot", prompt, prompts.SYSTEM, images, ("current-annotated", *goal_roles), response, parsed, iteration))
                if parsed.valid:
                    for label in parsed.value:
                        votes[label] += 1
            chosen = sorted(votes)
            if chosen:
                picked = np.array([next(c.pixel for c in candidates if c.number == n) for n in chosen])
                mean = picked.mean(axis=0)
                std = np.maximum(picked.std(axis=0), pivot.min_std_px)
            iterations.append(
                {
                    "samples": [[c.number, *_sampled_pixel(c)] for c in candidates],
                    "votes": dict(votes),
                    "mean": mean.tolist(),
                    "std": std.tolist(),
                }
            )
        stop_response = stop_future.result()
        record.details["pivot_iterations"] = iterations
        final = list(candidates)
        if votes:
            best = max(votes, key=lambda n: (votes[n], -_first_rank(last_parsed, n), -n))
            parsed = ParseResult(True, best, "", "votes", f"votes {dict(votes)}")
        else:
            final.append(self._candidate(obs, MEAN_NUMBER, mean))
            parsed = ParseResult(False, None, "no valid labels in the last iteration", "", "")
        stop_parsed = self._parse_stop_response(stop_response)
        record.add_call(self._call_record("stop", proposal.stop_prompt, "", proposal.stop_images, proposal.stop_image_roles, stop_response, stop_parsed))
        decision = self._finish(proposal, record, parsed, stop_parsed, candidates=final)
        if not parsed.valid:
            decision.action, decision.fallback = MEAN_NUMBER, "fallback:pivot_mean"
            record.action, record.fallback = MEAN_NUMBER, "fallback:pivot_mean"
        decision.annotated_chosen = self._draw(obs, final, decision.action)
        record.latency_s = time.perf_counter() - started
        self.last_decision = decision
        return decision

    @staticmethod
    def _parse_labels(response, valid, pick) -> ParseResult:
        if response.error:
            return ParseResult(False, reason=f"call failed: {response.error}")
        return parse_labels(response.text, valid, pick)


def _first_rank(parsed_answers, label: int) -> int:
    """Best (smallest) rank at which any call listed `label` (a tie-break between votes)."""
    ranks = [list(p.value).index(label) for p in parsed_answers if p.valid and label in p.value]
    return min(ranks) if ranks else 99
