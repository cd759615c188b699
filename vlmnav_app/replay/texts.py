"""What a replayed step says in words: the prompt, the raw answers, the parsed action, who
chose, latency, tokens, cost, and the one-line caption of a video frame. From the stored event
and record only (plain strings: the viewer passes them through safe_text, the HTML export sets
them as text, never as markup)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from vlmnav_app.plugins import BACKENDS

from .reader import ReplayEpisode, ReplayStep


@dataclass(frozen=True)
class StepTexts:
    prompt: str
    answer: str
    parsed: str
    chosen: str  # "action 2 (the VLM's choice)", "STOP (human); the VLM chose 3", ...
    usage: str  # latency, tokens, cost
    outcome: str  # where it ended: collided, distance to the goal


def step_texts(step: ReplayStep, backend: str) -> StepTexts:
    """`backend`: the episode's (the step's own stored name when it has one wins); required, so
    that no front end words an oracle's step as the VLM's."""
    record = step.record or {}
    calls = [c for c in record.get("calls", []) if isinstance(c, dict)]
    return StepTexts(
        prompt=_prompt(calls),
        answer="\n\n".join(f"[{_title(c)}]\n{c.get('raw_text') or '(no answer: ' + str(c.get('error')) + ')'}"
                           for c in calls) or "(the VLM was not asked at this step)",
        parsed=_parsed(step.event.get("decision")),
        chosen=chosen_text(step.event, str(step.extras.get("backend") or backend)),
        usage=_usage(record, step.event.get("usage") or {}),
        outcome=_outcome(step.event.get("outcome") or {}),
    )


def _title(call: dict[str, Any]) -> str:
    iteration = call.get("iteration")
    return str(call.get("kind", "call")) + (f" (iteration {iteration + 1})" if isinstance(iteration, int) else "")


def _prompt(calls: list[dict[str, Any]]) -> str:
    parts: list[str] = []
    for call in calls:
        roles = ", ".join(str(r) for r in call.get("image_roles", []))
        head = f"[{_title(call)} question, with image(s): {roles}]" if roles else f"[{_title(call)} question]"
        system = f"[system]\n{call['system']}\n\n" if call.get("system") and not parts else ""
        parts.append(f"{system}{head}\n{call.get('prompt', '')}")
    return "\n\n".join(parts) or "(no prompt: the VLM was not asked at this step)"


def _parsed(decision: Any) -> str:
    if not isinstance(decision, dict):
        return "n/a (no VLM decision)"
    if decision.get("stop"):
        return "STOP"
    action = decision.get("action")
    if action is None:
        return f"no motion ({decision.get('reason') or decision.get('fallback')})"
    text = f"action {action}"
    if not decision.get("valid", True):
        text += f" (fallback: {decision.get('reason') or decision.get('fallback')})"
    if decision.get("stop_answer") is not None:
        text += f"; stop question: {'yes' if decision['stop_answer'] else 'no'}"
    return text


def model_words(backend: str) -> str:
    """"the oracle" for a privileged backend (plugins.PluginSpec.privileged: not a VLM), else
    "the VLM". `backend` is a registry name (what the run format stores) or, for an `episode`
    run of the legacy layout, which stored only the label, a label that begins with it
    ("oracle (privileged, not a VLM)")."""
    name = backend if backend in BACKENDS else (backend.split(" (", 1)[0] if " (" in backend else "")
    return "the oracle" if name in BACKENDS and BACKENDS.spec(name).privileged else "the VLM"


def chosen_text(event: dict[str, Any], backend: str = "") -> str:
    """"action 2 by the oracle", "action 3 accepted by a human" (the model's choice, taken),
    "STOP by a human; the VLM chose 3" (the human's own)."""
    executed = event.get("executed") or {}
    chooser = executed.get("chooser", "vlm")
    if chooser == "teleop":
        return "a teleop move (not a step of the budget)"
    model = model_words(backend)
    number = executed.get("number")
    what = "STOP" if executed.get("stop") else ("no motion" if number is None else f"action {number}")
    vlm_choice = event.get("vlm_choice")  # stored only when a human executed something else
    if chooser == "human":
        asked = isinstance(event.get("decision"), dict)
        who = "accepted by a human" if asked and vlm_choice is None else "by a human"
        text = f"{what} {who}"
    else:
        text = f"{what} by {model if chooser == 'vlm' else chooser}"
    if vlm_choice is not None:
        text += f"; {model} chose {'STOP' if vlm_choice == -1 else vlm_choice}"
    return text


def _usage(record: dict[str, Any], usage: dict[str, Any]) -> str:
    latency = record.get("latency_s")
    latency_text = f"{latency * 1000:.0f} ms" if isinstance(latency, (int, float)) and record.get("calls") else "n/a"
    return (f"latency {latency_text} · tokens {usage.get('input_tokens', 0)} in / {usage.get('output_tokens', 0)} out"
            f" · cost ${float(usage.get('cost_usd') or 0.0):.5f}")


def _outcome(outcome: dict[str, Any]) -> str:
    distance = outcome.get("distance_to_goal_m")
    parts = ["collided" if outcome.get("collided") else "no collision"]
    if outcome.get("in_region"):
        parts.append("inside the success region")
    elif distance is None and outcome.get("in_region") is None:
        parts.append("goal not located")
    else:
        parts.append(f"{distance:.2f} m to the success region" if isinstance(distance, (int, float)) else "goal unreachable")
    return ", ".join(parts)


def step_title(episode: ReplayEpisode, position: int) -> str:
    """"Step 3/12 · subtask 1: sofa" (1-based for people)."""
    step = episode.steps[position]
    goals = episode.goals
    goal = goals[step.subtask] if step.subtask < len(goals) else (goals[-1] if goals else "")
    subtask = f" · subtask {step.subtask + 1}/{len(goals)}" if len(goals) > 1 else ""
    return f"Step {position + 1}/{len(episode.steps)}{subtask} · goal: {goal or 'n/a'}"


def caption(episode: ReplayEpisode, position: int) -> str:
    """A video frame's caption: goal, step, action chosen, by whom, outcome."""
    step = episode.steps[position]
    texts = step_texts(step, episode.chooser)
    return f"{step_title(episode, position)}\n{texts.chosen} · {texts.outcome}"
