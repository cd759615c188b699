"""Per-step time of the method's pipeline without the VLM call (`vlmnav-app perf-method`).

One step = propose (navigability, map probe, proposer, projection, prompts) + the JPEG encoding
a remote backend does for the action and stop images (cv2.imencode, longest side <= 1024, quality
85, as vlm/images.py's defaults) + decide with an instant offline policy (threads, parsing) +
commit (merging the map patch). Observations come from the pure-numpy synthetic room
(synthetic.demo_room) along a loop, so the explored map grows as in an episode; rendering them is
not timed.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from vlmnav_app.types import Goal, Pose2D
from vlmnav_app.vlm.protocol import CallContext, VLMResponse

from vlmnav_app.method import synthetic
from vlmnav_app.method.agents import make_agent
from vlmnav_app.method.settings import MethodSettings

JPEG_MAX_SIDE = 1024
JPEG_QUALITY = 85
STAGES = ("navigability", "map", "proposer", "projection", "prompts", "jpeg", "decide", "commit", "total")


class InstantPolicy:
    """Answers at once, in the format a model uses (so the real parser runs)."""

    name, model, privileged = "instant", "", False

    def generate(self, images, prompt, *, system="", context: CallContext | None = None) -> VLMResponse:
        if context is not None and context.kind == "stop":
            return VLMResponse(text="{'done': 0}")
        if context is not None and context.kind == "pivot":
            return VLMResponse(text="{'points': %s}" % list(context.valid_actions[: context.pick]))
        valid = context.valid_actions if context is not None else (0,)
        return VLMResponse(text="Going on. {'action': %d}" % max(valid))


@dataclass
class PerfResult:
    method: str
    mode: str
    width: int
    height: int
    steps: int
    stages_ms: dict[str, list[float]] = field(default_factory=dict)

    def median(self, stage: str) -> float:
        values = self.stages_ms.get(stage, [])
        return statistics.median(values) if values else float("nan")

    def p90(self, stage: str) -> float:
        values = sorted(self.stages_ms.get(stage, []))
        return values[min(len(values) - 1, int(math.ceil(0.9 * len(values))) - 1)] if values else float("nan")

    def to_json(self) -> dict:
        return {
            "method": self.method,
            "mode": self.mode,
            "resolution": f"{self.width}x{self.height}",
            "steps": self.steps,
            "median_ms": {s: round(self.median(s), 2) for s in STAGES if s in self.stages_ms},
            "p90_ms": {s: round(self.p90(s), 2) for s in STAGES if s in self.stages_ms},
        }


def loop_poses(steps: int) -> list[Pose2D]:
    """Poses on a 1.2 m circle inside the demo room, facing along it."""
    poses = []
    for i in range(steps):
        a = 2 * math.pi * i / max(steps, 1)
        poses.append(Pose2D(0.9 + 1.2 * math.cos(a), 1.2 * math.sin(a), a + math.pi / 2))
    return poses


def encode_jpeg(image: np.ndarray) -> bytes:
    height, width = image.shape[:2]
    scale = JPEG_MAX_SIDE / max(height, width)
    if scale < 1.0:
        image = cv2.resize(image, (round(width * scale), round(height * scale)), interpolation=cv2.INTER_AREA)
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    assert ok
    return data.tobytes()


def measure(method: str = "vlmnav", width: int = 640, height: int = 360, steps: int = 30, mode: str = "footprint", warmup: int = 2) -> PerfResult:
    settings = MethodSettings().with_overrides(navigability={"mode": mode})
    agent = make_agent(method, settings, InstantPolicy())
    agent.reset(Goal.of_category("sofa"))
    scene, k = synthetic.demo_room(), synthetic.intrinsics(width, height)
    observations = [synthetic.render(scene, pose, k) for pose in loop_poses(steps + warmup)]
    result = PerfResult(method, mode if method == "vlmnav" else "-", width, height, steps)
    for index, obs in enumerate(observations):
        started = time.perf_counter()
        proposal = agent.propose(obs)
        t_jpeg = time.perf_counter()
        for image in (*proposal.action_images, *proposal.stop_images):
            encode_jpeg(image)
        t_decide = time.perf_counter()
        decision = agent.decide(proposal)
        t_commit = time.perf_counter()
        agent.commit(proposal, decision)
        done = time.perf_counter()
        if index < warmup:
            continue
        stages = dict(proposal.timings_ms)
        stages["jpeg"] = (t_decide - t_jpeg) * 1000.0
        stages["decide"] = (t_commit - t_decide) * 1000.0
        stages["commit"] = (done - t_commit) * 1000.0
        stages["total"] = (done - started) * 1000.0
        for stage, value in stages.items():
            result.stages_ms.setdefault(stage, []).append(value)
    return result


def format_table(results: list[PerfResult]) -> str:
    header = ["method", "mode", "resolution"] + [f"{s} ms" for s in STAGES]
    rows = [" | ".join(header), " | ".join("---" for _ in header)]
    for r in results:
        cells = [r.method, r.mode, f"{r.width}x{r.height}"]
        cells += [f"{r.median(s):.1f}" if s in r.stages_ms else "-" for s in STAGES]
        rows.append(" | ".join(cells))
    return "\n".join(f"| {row} |" for row in rows)
