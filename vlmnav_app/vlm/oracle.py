"""The oracle: an offline, PRIVILEGED policy that reads ground truth. Not a VLM.

It answers from privileged ground truth the simulator hands over in ONE call,
`set_ground_truth(field, simulate_move)`: the geodesic distance to the goal (a `GeodesicField`)
and a dry run of the simulator's collision-checked move (`NavEnv.dry_run_move`: the episode's
sliding setting, from a given pose, changing nothing), plus the privileged `CallContext` the agent
attaches to each call (valid numbers, where each action would end nominally, the pose). Useful to check the whole pipeline - proposer, projection, parser, simulator,
evaluation - without a model or a network, and as an upper bound for the action choices the
proposer offers. Results obtained with it must always be labelled `ORACLE_LABEL`.

Rules:
- action: among the numbers actually offered, the one that would really END closest to the goal
  by geodesic distance: each move (the turn and length that lead from the pose to its nominal
  endpoint) is dry-run with the simulator's collision-checked motion, so a move into a wall is
  valued where the body stops or slides to, not where the arrow ends (a VLM sees the wall).
  Turn-around (no endpoint) is valued by a dry-run probe move of `turn_probe_m` straight behind
  the agent: "what the best move after turning could reach", approximated by one straight move
  back; a probe blocked at once is worth the current pose's distance (turning makes no progress by
  itself). Any other action that only turns (`CallContext.turns`, e.g. VLMnav's side turns) is
  valued the same way, with the probe along the heading it turns to. Ties (above all: every
  action that ends inside the success region is worth 0): the one that travels least (an
  in-place turn travels nothing: what SPL rewards once there), then a move or a side turn rather
  than turning around, then the lower number. Without a move simulator
  (`set_goal_field`, kept for synthetic fields in tests) the nominal endpoints are valued, a
  probe in an obstacle or off the map at the current pose's distance: blind to walls.
- stop: yes exactly when the current pose is inside the goal's success region.
- pivot: the `pick` labels whose endpoints are closest, closest first.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Protocol, Sequence

import numpy as np

from vlmnav_app.types import Pose2D

from .answers import action_answer, describe_numbers, pivot_answer, stop_answer
from .protocol import CallContext, VLMResponse

ORACLE_LABEL = "oracle (privileged, not a VLM)"
TURN_AROUND = 0


class GoalField(Protocol):
    """What the oracle needs from the simulator's GeodesicField."""

    def distance(self, x: float, y: float) -> float: ...

    def in_region(self, x: float, y: float) -> bool: ...


class SimulatedMove(Protocol):
    """What the oracle reads from a dry-run move (the simulator's MoveResult)."""

    pose: Pose2D
    collided: bool
    distance_travelled: float


# (pose, theta, r) -> where the collision-checked move would end; must not change the world.
MoveSimulator = Callable[[Pose2D, float, float], SimulatedMove]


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
        self._simulate: MoveSimulator | None = None
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"OracleBackend({ORACLE_LABEL})"

    def set_ground_truth(self, field: GoalField | None, simulate_move: MoveSimulator | None) -> None:
        """The one privileged hand-off from the simulator: the current goal's geodesic field
        and a dry run of the episode's collision-checked move. Call again whenever the goal
        changes (None, None when the goal is not in the scene)."""
        with self._lock:
            self._field, self._simulate = field, simulate_move

    def set_goal_field(self, field: GoalField | None) -> None:
        """The field alone: actions are then valued at their nominal endpoints (blind to walls;
        for synthetic fields in tests). Episodes hand over `set_ground_truth`."""
        self.set_ground_truth(field, None)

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
            field, simulate = self._field, self._simulate
        if field is None:
            return _failed("oracle: no goal field set (call set_ground_truth first)", started)
        if context is None:
            return _failed("oracle: the call carries no CallContext, nothing to judge", started)
        if context.kind == "stop":
            text = self._stop(field, context)
        elif not context.valid_actions:
            return _failed("oracle: the call offers no valid actions", started)
        elif context.kind == "pivot":
            text = self._pivot(_Valuer(field, simulate, context, self.settings), context)
        else:
            text = self._action(_Valuer(field, simulate, context, self.settings), context)
        if text is None:
            return _failed("oracle: the call carries no pose", started)
        return VLMResponse(text=text, model="", latency_s=time.monotonic() - started, finish_reason="oracle")

    # -- the three questions ----------------------------------------------------------------
    def _action(self, valuer: "_Valuer", context: CallContext) -> str:
        values = {n: valuer.value(n) for n in context.valid_actions}
        best = min(values, key=lambda n: (_rounded(values[n]), _rounded(valuer.travel.get(n, 0.0)), n == TURN_AROUND, n))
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
        blocked = sorted(n for n in values if valuer.blocked.get(n))
        if blocked and valuer.simulate is not None:
            reason += f" Blocked by an obstacle (valued where the body would stop): {describe_numbers(tuple(blocked))}."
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

    def _pivot(self, valuer: "_Valuer", context: CallContext) -> str:
        values = {n: valuer.value(n) for n in context.valid_actions}
        ranked = sorted(values, key=lambda n: (_rounded(values[n]), n))
        chosen = ranked[: max(1, context.pick)]
        listed = ", ".join(f"{n} ({values[n]:.2f} m)" for n in chosen)
        reason = f"closest endpoints to the goal by geodesic distance: {listed}."
        return f"Oracle (privileged): {reason}\n{pivot_answer(chosen)}"


@dataclass(frozen=True)
class ActionOutcome:
    """What one offered action would really do, valued as the oracle values it (privileged)."""

    number: int
    distance_after_m: float  # geodesic distance to the goal's region where the dry run ends
    collided: bool  # the dry-run move hit an obstacle (it stops or slides there)
    travelled_m: float


def action_outcomes(field: GoalField, simulate_move: MoveSimulator, context: CallContext,
                    settings: OracleSettings = OracleSettings()) -> dict[int, ActionOutcome]:
    """Every offered action of one call (`context.valid_actions`) valued exactly as the oracle's
    answer is: the collision-checked dry run, then the geodesic. For teaching views that show
    what each candidate would really do (vlmnav_app/lab)."""
    valuer = _Valuer(field, simulate_move, context, settings)
    values = {n: valuer.value(n) for n in context.valid_actions}
    return {n: ActionOutcome(n, float(values[n]), bool(valuer.blocked.get(n, False)), float(valuer.travel.get(n, 0.0)))
            for n in context.valid_actions}


class _Valuer:
    """Values the actions of one call: where each would really end (dry run), by geodesic distance."""

    def __init__(self, field: GoalField, simulate: MoveSimulator | None, context: CallContext, settings: OracleSettings):
        self.field, self.simulate, self.context, self.settings = field, simulate, context, settings
        self.blocked: dict[int, bool] = {}
        self.travel: dict[int, float] = {}  # metres each dry-run move covers (in-place turns: 0)

    def value(self, number: int) -> float:
        context = self.context
        endpoint = context.endpoints.get(number)
        if endpoint is not None:
            if self.simulate is None or context.pose is None:
                return float(self.field.distance(*endpoint))
            x, y, yaw = context.pose
            dx, dy = endpoint[0] - x, endpoint[1] - y
            return self._moved(self.simulate, context.pose, number, math.atan2(dy, dx) - yaw, math.hypot(dx, dy))
        turn = context.turns.get(number, math.pi if number == TURN_AROUND else None)
        if turn is None or context.pose is None:
            return math.inf  # an action we cannot place
        x, y, yaw = context.pose
        probe_m = self.settings.turn_probe_m
        if self.simulate is not None:
            return self._moved(self.simulate, context.pose, None, turn, probe_m)
        heading = yaw + turn
        behind = float(self.field.distance(x + probe_m * math.cos(heading), y + probe_m * math.sin(heading)))
        return behind if math.isfinite(behind) else float(self.field.distance(x, y))

    def _moved(self, simulate: MoveSimulator, pose: tuple[float, float, float], number: int | None,
               theta: float, r: float) -> float:
        """Geodesic distance where the dry-run move from the call's `pose` ends."""
        result = simulate(Pose2D(*pose), theta, r)
        if number is not None:
            self.blocked[number] = bool(result.collided)
            self.travel[number] = float(result.distance_travelled)
        return float(self.field.distance(result.pose.x, result.pose.y))


def _rounded(value: float) -> float:
    """Distances equal to a tenth of a millimetre count as ties (deterministic tie-breaks)."""
    return value if math.isinf(value) else round(value, 4)


def _failed(message: str, started: float) -> VLMResponse:
    return VLMResponse(text="", error=message, latency_s=time.monotonic() - started)
