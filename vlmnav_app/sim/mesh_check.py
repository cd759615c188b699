"""What `scenes validate` says of a mesh home: its navigable floor for the agent, which objects
the agent can get near, and the loader's notes (stairs, upper storeys). No pybullet world: the
same footprints and occupancy grid the simulator uses, so what it says is what an episode gets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlmnav_app.defaults import SUCCESS_DISTANCE_M
from vlmnav_app.errors import SceneError
from vlmnav_app.scenes.parts import scene_parts

from .footprint import Footprints
from .motion import AgentConfig
from .occupancy import OccupancyGrid

MIN_NAVIGABLE_M2 = 1.0


@dataclass(frozen=True)
class MeshReport:
    navigable_m2: float
    largest_share: float  # of the navigable area, in its largest connected piece
    reachable: tuple[str, ...]  # objects with navigable floor of that piece within reach
    unreachable: tuple[str, ...]
    notes: tuple[str, ...]

    def lines(self) -> list[str]:
        out = [f"navigable floor {self.navigable_m2:.1f} m^2 ({self.largest_share:.0%} in one connected piece); "
               f"{len(self.reachable)} of {len(self.reachable) + len(self.unreachable)} objects reachable"]
        if self.unreachable:
            out.append("not reachable within " f"{SUCCESS_DISTANCE_M:g} m: " + ", ".join(self.unreachable[:12])
                       + (" ..." if len(self.unreachable) > 12 else ""))
        return out + [f"note: {note}" for note in self.notes]


def check_mesh_home(scene, agent: AgentConfig | None = None) -> MeshReport:
    parts = scene_parts(scene)
    grid = OccupancyGrid(parts, agent or AgentConfig())
    area = float(grid.free.sum()) * grid.cell**2
    if area < MIN_NAVIGABLE_M2:
        raise SceneError(scene.source or scene.name, "floor", f"{area:.2f} m^2 navigable for an agent of radius "
                         f"{grid.agent.radius_m} m and height {grid.agent.height_m} m: no floor to walk on")
    labels = grid.components
    sizes = np.bincount(labels[labels >= 0])
    main = labels == int(np.argmax(sizes))
    xs, ys = grid.cell_centers()
    points = np.stack([xs[main], ys[main]], axis=1)
    reachable: list[str] = []
    unreachable: list[str] = []
    by_owner: dict[str, list] = {}
    for part in parts:
        by_owner.setdefault(part.owner, []).append(part)
    for obj in scene.objects:
        distance, _ = Footprints.from_parts(by_owner[obj.id]).obstacle_distance(points)
        (reachable if len(distance) and distance.min() <= SUCCESS_DISTANCE_M else unreachable).append(obj.id)
    notes = tuple(scene.mesh.notes) if scene.mesh is not None else ()
    return MeshReport(area, float(sizes.max()) / float(sizes.sum()), tuple(reachable), tuple(unreachable), notes)
