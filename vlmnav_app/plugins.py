"""One registry per plugin kind: methods, VLM backends, navigability modes (Gymnasium's
`register` / `make` idea). Every CLI's choices, every settings check and every console dropdown
reads these; adding a method is one `METHODS.register(...)` line here.

Entries name their implementation by an import path ("module:attribute") that is imported only
by `make`, so listing the names (`--help`, argparse choices) imports nothing heavy.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module
from typing import Any

from .errors import UserError


@dataclass(frozen=True)
class PluginSpec:
    name: str
    entry_point: str | None  # "module:attribute", or None for a plain choice (a mode)
    summary: str = ""
    # Capability flags, read instead of name checks. privileged: reads ground truth (the goal's
    # geodesic field) that no VLM has, so its numbers are an upper bound, never a VLM's result.
    privileged: bool = False
    # uses_navigability: a method whose candidates come from the navigability mode (its row in a
    # table names the mode); takes_stop_probability: a backend that answers the stop question by
    # chance (random_stop_probability is one of its settings, part of a run's fingerprint).
    uses_navigability: bool = False
    takes_stop_probability: bool = False
    # What a process that will build this imports ahead, before it knows the run (an eval's
    # worker processes are forked with them imported): modules the entry point imports only
    # when it builds, such as a backend's SDK.
    warm_imports: tuple[str, ...] = ()

    def load(self) -> Any:
        if self.entry_point is None:
            raise TypeError(f"{self.name!r} is a choice, not something to build")
        module, _, attribute = self.entry_point.partition(":")
        return getattr(import_module(module), attribute)


class Registry:
    """Names in registration order (the first is the default a dropdown shows first)."""

    def __init__(self, kind: str):
        self.kind = kind
        self._specs: dict[str, PluginSpec] = {}

    def register(self, name: str, entry_point: str | None = None, summary: str = "", *,
                 privileged: bool = False, uses_navigability: bool = False,
                 takes_stop_probability: bool = False, warm_imports: tuple[str, ...] = ()) -> None:
        if name in self._specs:
            raise ValueError(f"{self.kind} {name!r} is already registered")
        self._specs[name] = PluginSpec(name, entry_point, summary, privileged, uses_navigability,
                                       takes_stop_probability, warm_imports)

    def names(self) -> tuple[str, ...]:
        return tuple(self._specs)

    @property
    def default(self) -> str:
        """The first registered name: the default wherever a setting is left unset."""
        return next(iter(self._specs))

    def __contains__(self, name: object) -> bool:
        return name in self._specs

    def spec(self, name: str) -> PluginSpec:
        if name not in self._specs:
            raise UserError(f"unknown {self.kind} {name!r}; choose one of: {', '.join(self._specs)}")
        return self._specs[name]

    def make(self, name: str, *args: Any, **kwargs: Any) -> Any:
        return self.spec(name).load()(*args, **kwargs)


METHODS = Registry("method")
METHODS.register("vlmnav", "vlmnav_app.method.agents.vlmnav:VLMnavAgent", "VLMnav (navigability + explored map)",
                 uses_navigability=True)
METHODS.register("wo_nav", "vlmnav_app.method.agents.wo_nav:WoNavAgent", "VLMnav without navigability")
METHODS.register("prompt_only", "vlmnav_app.method.agents.prompt_only:PromptOnlyAgent", "fixed arrows, no depth")
METHODS.register("pivot", "vlmnav_app.method.agents.pivot:PivotAgent", "PIVOT: iterated visual prompting")

BACKENDS = Registry("VLM backend")
BACKENDS.register("gemini", "vlmnav_app.vlm.registry:build_gemini", "Google Gemini (GEMINI_API_KEY)",
                  warm_imports=("vlmnav_app.vlm.gemini", "google.genai", "google.genai.types"))
BACKENDS.register("openai", "vlmnav_app.vlm.registry:build_openai", "OpenAI-compatible server",
                  warm_imports=("vlmnav_app.vlm.openai_compat", "openai"))
BACKENDS.register("oracle", "vlmnav_app.vlm.registry:build_oracle", "privileged offline policy, not a VLM",
                  privileged=True)
BACKENDS.register("random", "vlmnav_app.vlm.registry:build_random", "seeded random policy (the floor)",
                  takes_stop_probability=True)



def backend_display(name: str, model: str = "") -> str:
    """A backend as every table, summary and plot names it: "gemini (gemini-flash-latest)",
    "oracle (privileged, not a VLM)"."""
    details = [model] if model else []
    if name in BACKENDS and BACKENDS.spec(name).privileged:
        details.append("privileged, not a VLM")
    return f"{name} ({', '.join(details)})" if details else name


NAVIGABILITY_MODES = Registry("navigability mode")
NAVIGABILITY_MODES.register("footprint", summary="top-down grid inflated by the agent's radius (default)")
NAVIGABILITY_MODES.register("ray", summary="one-pixel rays in the image (the paper's code)")
NAVIGABILITY_MODES.register("floor-seg", summary="the instance mask's floor instead of depth")
