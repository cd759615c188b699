"""A seeded random policy: a floor to compare models against. Offline, not privileged.

action: uniform over the valid numbers of the call. stop: "yes" with probability
`stop_probability`. The default 0 never says yes: success needs a stop call, so this policy then
never succeeds and only shows how far wandering gets (distance to goal, coverage); set e.g. 0.1
for a random baseline that can succeed by luck.
pivot: `pick` distinct labels uniformly. Answers are text in the VLM answer format.

Each call kind draws from its own generator, so the action and stop calls that the agent makes
concurrently cannot change each other's draws: a seed gives the same episode every time.
"""

from __future__ import annotations

import random
import threading
import time
import zlib
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .answers import action_answer, pivot_answer, stop_answer
from .protocol import CallContext, VLMResponse


@dataclass(frozen=True)
class RandomSettings:
    seed: int = 0
    stop_probability: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.stop_probability <= 1.0:
            raise ValueError("stop_probability must be in [0, 1]")


class RandomBackend:
    name = "random"
    model = ""
    privileged = False
    label = "random policy (not a VLM)"

    def __init__(self, settings: RandomSettings = RandomSettings()):
        self.settings = settings
        self._lock = threading.Lock()
        self.reset(settings.seed)

    def __repr__(self) -> str:
        return f"RandomBackend(seed={self.settings.seed}, stop_probability={self.settings.stop_probability})"

    def reset(self, seed: int | None = None) -> None:
        """Restart the generators (e.g. per episode, with the episode's seed)."""
        base = self.settings.seed if seed is None else seed
        with self._lock:
            self._rngs = {kind: random.Random(base * 1000003 + zlib.crc32(kind.encode())) for kind in ("action", "stop", "pivot")}

    def generate(
        self,
        images: Sequence[np.ndarray],
        prompt: str,
        *,
        system: str = "",
        context: CallContext | None = None,
    ) -> VLMResponse:
        started = time.monotonic()
        if context is None:
            return VLMResponse(text="", error="random policy: the call carries no CallContext")
        with self._lock:
            rng = self._rngs[context.kind]
            if context.kind == "stop":
                text = stop_answer(rng.random() < self.settings.stop_probability)
            elif not context.valid_actions:
                return VLMResponse(text="", error="random policy: the call offers no valid actions")
            elif context.kind == "pivot":
                labels = sorted(context.valid_actions)
                text = pivot_answer(rng.sample(labels, min(len(labels), max(1, context.pick))))
            else:
                text = action_answer(rng.choice(sorted(context.valid_actions)))
        return VLMResponse(text=f"Random policy.\n{text}", latency_s=time.monotonic() - started, finish_reason="random")
