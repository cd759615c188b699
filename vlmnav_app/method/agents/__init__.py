"""The agents: `make_agent(name, settings, backend)` for "vlmnav", "wo_nav", "prompt_only",
"pivot". The contract is in base.py and docs/ARCHITECTURE.md ("Method")."""

from __future__ import annotations

from vlmnav_app.errors import UserError
from vlmnav_app.vlm.protocol import VLMBackend

from ..settings import MethodSettings
from .base import STOP_CHOICE, BaseAgent, Decision, Proposal, choose_fallback
from .pivot import PivotAgent
from .prompt_only import PromptOnlyAgent
from .vlmnav import VLMnavAgent
from .wo_nav import WoNavAgent

AGENTS: dict[str, type[BaseAgent]] = {
    "vlmnav": VLMnavAgent,
    "wo_nav": WoNavAgent,
    "prompt_only": PromptOnlyAgent,
    "pivot": PivotAgent,
}
AGENT_NAMES = tuple(AGENTS)


def make_agent(name: str, settings: MethodSettings | None = None, backend: VLMBackend | None = None) -> BaseAgent:
    """An agent by name. `backend` answers every call (a VLM or an offline policy)."""
    if name not in AGENTS:
        raise UserError(f"unknown method {name!r}; choose one of: {', '.join(AGENT_NAMES)}")
    if backend is None:
        raise UserError(f"method {name!r} needs a backend (a VLM or an offline policy)")
    return AGENTS[name](settings or MethodSettings(), backend)


__all__ = [
    "AGENTS",
    "AGENT_NAMES",
    "STOP_CHOICE",
    "BaseAgent",
    "Decision",
    "PivotAgent",
    "PromptOnlyAgent",
    "Proposal",
    "VLMnavAgent",
    "WoNavAgent",
    "choose_fallback",
    "make_agent",
]
