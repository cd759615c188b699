"""What if: the episode's method re-proposed on the SAME pose with other settings, without
stepping. A camera change (FOV, resolution) re-renders that pose through the simulator's pure
render path (`NavEnv.render_pose`); everything else re-proposes on the episode's observation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlmnav_app.core.build import camera_config
from vlmnav_app.method.agents import Proposal
from vlmnav_app.types import Observation

from .agents import lab_agent
from .context import LabContext
from .flags import command_line
from .settings import WhatIf


@dataclass
class WhatIfResult:
    whatif: WhatIf
    observation: Observation
    proposal: Proposal
    map_image: np.ndarray
    command: str  # the CLI that reproduces these settings

    @property
    def image(self) -> np.ndarray:
        return self.proposal.annotated


def observation_for(context: LabContext, settings) -> Observation:
    """The episode's observation when the camera is unchanged, else the same pose re-rendered."""
    camera = camera_config(settings)
    if camera == context.env.camera:
        return context.observation
    return context.env.render_pose(context.observation.pose, camera)


def what_if(context: LabContext, whatif: WhatIf, history=None) -> WhatIfResult:
    settings = whatif.episode_settings(context.settings)
    observation = observation_for(context, settings)
    agent = lab_agent(context, settings.method, settings, history=history)
    proposal = agent.propose(observation)
    return WhatIfResult(whatif, observation, proposal, agent.render_map(proposal), command_line(settings))
