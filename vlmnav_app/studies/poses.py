"""A protocol's explicit starts checked against their scenes before anyone connects.

The protocol file only knows that a start is three finite numbers; `start = [1e6, -1e6, 0]`
passed that and then failed for every participant when the episode began. Here a start must be
where a seed's random start could be (sim/env.py): on the scene's navigable floor for the
agent's cylinder (a free cell of the occupancy grid, obstacles inflated by the radius) in the
grid's largest connected part (the flat's floor, not a pocket behind furniture or outside the
walls), and the cylinder itself must overlap nothing there. One line names the episode if not.
"""

from __future__ import annotations

from vlmnav_app.errors import UserError
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.sim.motion import AgentBody
from vlmnav_app.sim.occupancy import OccupancyGrid

from .protocol import EpisodeSpec


class FloorCheck:
    """One scene's occupancy grid and agent body, built once for all the starts in it."""

    def __init__(self, scene):
        parts = scene_parts(scene)
        self.grid = OccupancyGrid(parts)
        self.body = AgentBody(parts)
        labels = self.grid.components
        counts = [int((labels == label).sum()) for label in range(int(labels.max()) + 1)]
        self.floor = max(range(len(counts)), key=counts.__getitem__) if counts else -1

    def problem(self, x: float, y: float) -> str | None:
        row, col = self.grid.world_to_cell(x, y)
        if not self.grid.inside(row, col):
            return "outside the scene"
        if not self.grid.free[row, col] or not self.body.is_free(x, y):
            return "inside an obstacle or too close to one for the agent"
        if self.grid.components[row, col] != self.floor:
            return "not on the scene's main floor (a pocket the agent cannot leave)"
        return None


def check_starts(specs: list[tuple[str, EpisodeSpec]], scenes: dict) -> None:
    """`specs`: (where, episode) pairs; `scenes`: the loaded scene of each scene name."""
    checks: dict[str, FloorCheck] = {}
    for where, spec in specs:
        if spec.start is None:
            continue
        check = checks.get(spec.scene) or checks.setdefault(spec.scene, FloorCheck(scenes[spec.scene]))
        x, y, _ = spec.start
        problem = check.problem(x, y)
        if problem:
            raise UserError(f"study: {where}: start [{x:g}, {y:g}] in scene {spec.scene!r} is {problem}")
