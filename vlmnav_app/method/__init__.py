"""The VLMnav method and the paper's baselines, pure numpy/OpenCV (no pybullet, viser, network).

    from vlmnav_app.method import MethodSettings, make_agent
    agent = make_agent("vlmnav", MethodSettings(), backend)
    agent.reset(goal)
    proposal = agent.propose(obs); decision = agent.decide(proposal)
    action = agent.commit(proposal, decision)        # -> PolarAction for env.step

See docs/METHOD.md for the method, the settings and where they deviate from the paper.
"""

from .agents import AGENT_NAMES, STOP_CHOICE, BaseAgent, Decision, Proposal, make_agent
from .records import CallRecord, StepRecord
from .settings import MethodSettings

__all__ = [
    "AGENT_NAMES",
    "STOP_CHOICE",
    "BaseAgent",
    "CallRecord",
    "Decision",
    "MethodSettings",
    "Proposal",
    "StepRecord",
    "make_agent",
]
