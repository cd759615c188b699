"""The console's pipeline view of one proposal: the images of each stage.

    images = pipeline_images(proposal)
    # "annotated": the view as the model sees it; "navigability": floor mask in blue;
    # "rays": the mask plus A_initial as green rays; "grid": the footprint mode's top-down
    # free/obstacle grid; "map": the explored map around the agent with the candidates.

Keys are present only when the method has that stage (PIVOT and prompt-only have no map).
"""

from __future__ import annotations

import numpy as np

from .agents.base import Proposal


def pipeline_images(proposal: Proposal, map_size_m: float = 8.0, map_pixels: int = 400) -> dict[str, np.ndarray]:
    return proposal.pipeline_images(map_size_m=map_size_m, map_pixels=map_pixels)
