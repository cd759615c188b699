"""Agents for the lab's views: a method from the registry (`make_agent`, vlmnav_app/plugins.py)
with the settings the core's composition root derives, standing where the episode's own agent
stands (its explored map, its path, its turn and stop history), so that its `propose` is the one
that method would make at this step of this episode."""

from __future__ import annotations

from collections import deque

from vlmnav_app.core.build import method_settings
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.method import make_agent

from .context import LabContext


def lab_agent(context: LabContext, method: str, settings: EpisodeSettings | None = None, history=None):
    """`method`'s agent for `context` (settings: the episode's unless given); `history`: the
    (image, text) entries of the steps executed so far, of which it keeps its own K."""
    episode = (settings or context.settings).with_(method=method)
    agent = make_agent(method, method_settings(episode, context.seed), context.backend)
    agent.reset(context.goal)
    agent.adopt(context.agent)
    frames = agent.settings.history.frames
    if history is not None and frames > 0:
        agent.history = deque(list(history)[-frames:], maxlen=frames)
    return agent


def calls_per_step(agent) -> str:
    """How many VLM calls the method makes for one step, in words a class can read."""
    if agent.name == "pivot":
        pivot = agent.settings.pivot
        return f"{pivot.iterations * pivot.parallel_calls + 1} ({pivot.iterations} rounds of {pivot.parallel_calls} + the stop question)"
    redraw = "; 3 after a first yes to the stop question" if agent.settings.stop.first_yes_redraw and agent.name == "vlmnav" else ""
    return f"2 (action + stop question{redraw})"
