"""The oracle: an offline, PRIVILEGED policy that reads ground truth. Not a VLM.

It answers from the geodesic distance to the goal (a `GeodesicField` from the simulator) and the
privileged `CallContext` the agent attaches to each call (valid numbers, where each action ends,
the pose). Useful to check the whole pipeline - proposer, projection, parser, simulator,
evaluation - without a model or a network, and as an upper bound for the action choices the
proposer offers. Results obtained with it must always be labelled `ORACLE_LABEL`.

Rules:
- action: among the numbers actually offered, the one whose endpoint has the smallest geodesic
  distance to the goal. Turn-around (no endpoint) is valued at the geodesic distance of a probe
  point `turn_probe_m` straight behind the agent: "what the best move after turning could
  reach", approximated by one straight move back. A probe in an obstacle or off the map is
  valued at the current pose's distance (turning makes no progress by itself). Any other action
  that only turns (`CallContext.turns`, e.g. VLMnav's side turns) is valued the same way, with
  the probe `turn_probe_m` along the heading it turns to. Ties: a move or a side turn is
  preferred to turning around, then the lower number.
- stop: yes exactly when the current pose is inside the goal's success region.
- pivot: the `pick` labels whose endpoints are closest, closest first.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from .answers import action_answer, describe_numbers, pivot_answer, stop_answer
from .protocol import CallContext, VLMResponse

ORACLE_LABEL = "oracle (privileged, not a VLM)"
TURN_AROUND = 0


class GoalField(Protocol):
    """What the oracle needs from the simulator's GeodesicField."""

    def distance(self, x: float, y: float) -> float: ...

    def in_region(self, x: float, y: float) -> bool: ...


@dataclass(frozen=True)
class OracleSettings:
    turn_probe_m: float = 1.0  # how far behind the agent turn-around is valued (see module doc)


class OracleBackend:
    name = "oracle"
    model = ""
    privileged = True
    label = ORACLE_LABEL

    def __init__(self, settings: OracleSettings = OracleSettings()):
        self.settings = settings
        self._field: GoalField | None = None
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"OracleBackend({ORACLE_LABEL})"

    def set_goal_field(self, field: GoalField | None) -> None:
        """The geodesic field of the current goal; call again whenever the goal changes."""
        with self._lock:
            self._field = field

    def generate(
        self,
        images: Sequence[np.ndarray],
        prompt: str,
        *,
        system: str = "",
        context: CallContext | None = None,
    ) -> VLMResponse:
        started = time.monotonic()
        with self._lock:
            field = self._field
        if field is None:
            return _failed("oracle: no goal field set (call set_goal_field first)", started)
        if context is None:
            return _failed("oracle: the call carries no CallContext, nothing to judge", started)
        if context.kind == "stop":
            text = self._stop(field, context)
        elif not context.valid_actions:
            return _failed("oracle: the call offers no valid actions", started)
        elif context.kind == "pivot":
            text = self._pivot(field, context)
        else:
            text = self._action(field, context)
        if text is None:
            return _failed("oracle: the call carries no pose", started)
        return VLMResponse(text=text, model="", latency_s=time.monotonic() - started, finish_reason="oracle")

    # -- the three questions ----------------------------------------------------------------
    def _action(self, field: GoalField, context: CallContext) -> str:
        values = {n: self._value(field, context, n) for n in context.valid_actions}
        best = min(values, key=lambda n: (_rounded(values[n]), n == TURN_AROUND, n))
        offered = describe_numbers(context.valid_actions)
        if math.isinf(values[best]):
            reason = f"no offered action ends where the goal can be reached; choosing {best} of {offered}."
        elif len(values) == 1:
            reason = f"only action {best} is offered; it is valued at {values[best]:.2f} m from the goal by geodesic distance."
        elif best == TURN_AROUND and context.endpoints.get(best) is None:
            reason = (
                f"action 0 (turn around) is best: behind the agent is {values[best]:.2f} m from the "
                f"goal by geodesic distance, better than every move ahead of {offered}."
            )
        elif context.endpoints.get(best) is None:
            reason = (
                f"action {best} turns in place; {self.settings.turn_probe_m:.1f} m along the heading it "
                f"faces is {values[best]:.2f} m from the goal by geodesic distance, the best of {offered}."
            )
        else:
            reason = (
                f"action {best} ends {values[best]:.2f} m from the goal by geodesic distance, "
                f"the best of {offered}."
            )
        return f"Oracle (privileged): {reason}\n{action_answer(best)}"

    def _stop(self, field: GoalField, context: CallContext) -> str | None:
        if context.pose is None:
            return None
        x, y, _ = context.pose
        inside = bool(field.in_region(x, y))
        if inside:
            reason = "the agent is inside the goal's success region."
        else:
            reason = f"the agent is {field.distance(x, y):.2f} m from the goal by geodesic distance, not there yet."
        return f"Oracle (privileged): {reason}\n{stop_answer(inside)}"

    def _pivot(self, field: GoalField, context: CallContext) -> str:
        values = {n: self._value(field, context, n) for n in context.valid_actions}
        ranked = sorted(values, key=lambda n: (_rounded(values[n]), n))
        chosen = ranked[: max(1, context.pick)]
        listed = ", ".join(f"{n} ({values[n]:.2f} m)" for n in chosen)
        reason = f"closest endpoints to the goal by geodesic distance: {listed}."
        return f"Oracle (privileged): {reason}\n{pivot_answer(chosen)}"

    # -- valuing one action -----------------------------------------------------------------
    def _value(self, field: GoalField, context: CallContext, number: int) -> float:
        endpoint = context.endpoints.get(number)
        if endpoint is not None:
            return float(field.distance(*endpoint))
        turn = context.turns.get(number, math.pi if number == TURN_AROUND else None)
        if turn is None or context.pose is None:
            return math.inf  # an action we cannot place
        x, y, yaw = context.pose
        heading = yaw + turn
        probe = (x + self.settings.turn_probe_m * math.cos(heading), y + self.settings.turn_probe_m * math.sin(heading))
        behind = float(field.distance(*probe))
        return behind if math.isfinite(behind) else float(field.distance(x, y))


def _rounded(value: float) -> float:
    """Distances equal to a tenth of a millimetre count as ties (deterministic tie-breaks)."""
    return value if math.isinf(value) else round(value, 4)


def _failed(message: str, started: float) -> VLMResponse:
    return VLMResponse(text="", error=message, latency_s=time.monotonic() - started)
