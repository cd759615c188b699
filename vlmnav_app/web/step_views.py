"""What the browser shows of one step of the method: the exact texts a decision sends, and the
method's own stage images under the panel's names. The console's Pipeline tab and the lab's
Explain tab show them alike."""

from __future__ import annotations

import numpy as np

from .images import colorize_depth


def proposal_prompt(proposal) -> str:
    """The exact texts a decision sends: system text, action question, stop question."""
    parts = []
    if proposal.system_prompt:
        parts.append(f"[system]\n{proposal.system_prompt}")
    parts.append(f"[action question, with {len(proposal.action_images)} image(s): "
                 f"{', '.join(proposal.action_image_roles)}]\n{proposal.action_prompt}")
    if proposal.stop_prompt:
        parts.append(f"[stop question, with {len(proposal.stop_images)} image(s)]\n{proposal.stop_prompt}")
    return "\n\n".join(parts)


def pipeline_images(pending, with_choice: bool = True) -> dict[str, np.ndarray]:
    """A pending step's (episode_session.py's `Pending`: its observation, proposal and decision)
    depth (colourised), floor mask, initial rays, top-down grid, final proposals: the method's
    own stage images (`Proposal.pipeline_images`, without the explored map, which the agent view
    already shows) under the panel's names, plus the depth."""
    observation, proposal, decision = pending.observation, pending.proposal, pending.decision
    stages = proposal.pipeline_images(with_map=False)
    out = {}
    if proposal.navigability is not None:  # methods that use depth (PIVOT and prompt-only do not)
        out["depth"] = colorize_depth(observation.depth)
    for stage, name in (("navigability", "navigability"), ("rays", "initial_rays"), ("grid", "grid")):
        if stage in stages:
            out[name] = stages[stage]
    chosen = decision.annotated_chosen if decision is not None and with_choice and not decision.stop else None
    if chosen is not None and getattr(decision, "redraw", None) is not None:
        out["final_proposals"] = stages["annotated"]  # stage 4 as proposed; the VLM's drawing is stage 5
        out["confirmation"] = chosen
    else:
        out["final_proposals"] = chosen if chosen is not None else stages["annotated"]
    return out
