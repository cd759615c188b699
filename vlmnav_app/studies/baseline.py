"""Human baseline blocks (`kind = "episode"`, issue 27; Habitat-Web's human demonstrations are the
anchor): the participant drives whole episodes through the method's candidate arrows, Stop here and,
where the block allows, teleop moves; the model is never asked.

What is recorded, in the participant's folder, by the console's own recorder:

- every step in `steps.jsonl` (the console's step line, what a replay plays back), with the
  study's fields added: `participant`, `participant_number`, `block`, `kind` ("episode"), `item`,
  `eval_episode_id` (the eval episode's id, null for an inline episode; the line's own
  `episode_id` is the run format's, "<session> #<n>") and `human_input` (the number
  pressed, "stop", or "teleop:left" / "teleop:right" / "teleop:forward" / "teleop:turn_around");
- per episode one `episodes.jsonl` line (the console's episode line: outcome, success, steps,
  path_length) with the same study fields and the core's measures as eval computes them: `spl`,
  `shortest_path_m`, `path_length_m`, `stopped`, `teleop_moves`, `max_steps`. A line whose
  `outcome` is "abandoned" (the session was closed mid-episode) is no result: the report skips it.

No decision row is written (decisions.jsonl is for human-vs-VLM decisions: there is no model
choice here). Resuming rebuilds the episode from its start by pressing the recorded inputs
again (`replay_inputs`): the simulator is deterministic and no model is asked.
"""

from __future__ import annotations

import logging
import math
from typing import Any, Callable, Mapping

from vlmnav_app.core.recorder import Recorder

log = logging.getLogger(__name__)

KIND = "episode"
TELEOP_MOVES = ("left", "right", "forward", "turn_around")
FINISHED = ("success", "stopped", "budget")  # the console's episode outcomes that are results
POSE_TOLERANCE_M = 0.01


class StudyRecorder(Recorder):
    """The console's recorder; in an episode block its step and episode lines carry the study's
    fields (`step_extra`, `outcome`). Empty for a decision block: those lines stay as they were."""

    def __init__(self, directory, **kwargs):
        super().__init__(directory, **kwargs)
        self.step_extra: dict[str, Any] = {}
        self.outcome: Callable[[], dict[str, Any]] | None = None

    def record_step(self, env: Any, result: Any, episode: int, extras: Mapping[str, Any]) -> dict[str, str]:
        return super().record_step(env, result, episode, {**extras, **self.step_extra})

    def record_episode(self, summary: Mapping[str, Any]) -> None:
        extra = self.outcome() if self.outcome is not None else {}
        super().record_episode({**summary, **extra})


def outcome_fields(stepper: Any, fields: Mapping[str, Any]) -> dict[str, Any]:
    """The episode line's additions: the study's fields and the core's measures (never
    recomputed here: `stepper.values()` is what eval's episode record is made of)."""
    values = stepper.values()
    return {**fields, "spl": float(values["spl"]), "shortest_path_m": _finite(values["shortest_path_m"]),
            "path_length_m": float(values["path_length_m"]), "stopped": bool(values["stopped"]),
            "teleop_moves": int(values.get("teleop_moves") or 0), "max_steps": int(values["max_steps"]),
            "measured_success": float(values["success"])}


def _finite(value) -> float | None:
    value = float(value)
    return value if math.isfinite(value) else None


def press(session: Any, human_input: Any) -> None:
    """One recorded input, pressed again."""
    if isinstance(human_input, bool):
        raise ValueError(f"not an input: {human_input!r}")
    if isinstance(human_input, int):
        session.human_choice(human_input)
    elif human_input == "stop":
        session.stop_here()
    elif isinstance(human_input, str) and human_input.startswith("teleop:"):
        session.teleop(human_input.split(":", 1)[1])
    else:
        raise ValueError(f"not an input: {human_input!r}")


def replay_inputs(session: Any, lines: list[dict], begin: Callable[[], None]) -> bool:
    """Start the episode with `begin()` and press the inputs of `lines` (this episode's step
    lines, in order) again with recording off; returns whether the agent ended where the last
    line says (the simulator is deterministic, so it does)."""
    recording = session.recording
    session.recording = False
    try:
        begin()
        for line in lines:
            press(session, (line.get("extras") or {}).get("human_input"))
    finally:
        session.recording = recording
    if not lines:
        return True
    recorded = ((lines[-1].get("event") or {}).get("outcome") or {}).get("pose")
    pose = session.stepper.pose
    same = bool(recorded and math.hypot(pose.x - recorded[0], pose.y - recorded[1]) <= POSE_TOLERANCE_M)
    if not same:
        log.warning("resume: the rebuilt episode is at (%.2f, %.2f), the record says %s", pose.x, pose.y, recorded)
    return same
