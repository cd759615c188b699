"""What the Agent view tab shows: the image the VLM answered on.

Usually that is the step's proposal, the VLM's choice in green once it was asked. After a first
yes (vlmnav's two-stage stop, `stop.first_yes_redraw`) the VLM answered on a second drawing, the
same view with the confirmation moves: that drawing is shown, and while a person still has to
choose, the proposal whose numbers the buttons offer is shown under it. PIVOT's choice is among
its own final samples (drawn in the Pipeline tab); the agent view keeps the numbers a person picks.
"""

from __future__ import annotations

import numpy as np

from vlmnav_app.web.images import mosaic

VLM_DRAWING = "What the VLM answered on (after a first yes)"  # fits 512 px
YOUR_NUMBERS = "The numbers you can pick"


def agent_view_image(pending, *, show_vlm: bool, awaiting_human: bool) -> np.ndarray:
    """`pending`: the session's Pending (observation, proposal, candidates, decision)."""
    if not pending.candidates:
        return pending.observation.rgb  # the episode ended: nothing offered, no arrows
    proposal, decision = pending.proposal, pending.decision
    # A STOP highlights no arrow (its action question's number is not what the VLM chose).
    chosen = decision.annotated_chosen if (show_vlm and decision is not None and not decision.stop) else None
    if chosen is None:
        return proposal.annotated
    if getattr(decision, "redraw", None) is not None:
        if not awaiting_human:
            return chosen
        width = proposal.annotated.shape[1]
        return mosaic([(VLM_DRAWING, chosen), (YOUR_NUMBERS, proposal.annotated)], columns=1, tile_width=width)
    same_pool = pending.vlm_action is None or pending.vlm_action in pending.candidates
    return chosen if same_pool else proposal.annotated
