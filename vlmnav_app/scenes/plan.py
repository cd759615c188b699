"""Top-down plan of a scene (matplotlib): rooms, walls with their door gaps, object footprints."""

from __future__ import annotations

from pathlib import Path

from .geometry import object_footprint, part_footprint
from .parts import DOOR_HEIGHT, wall_parts
from .schema import Scene


def _light(color, amount: float = 0.55) -> tuple[float, float, float]:
    return tuple(c / 255 + (1 - c / 255) * amount for c in color)  # type: ignore[return-value]


def _label_color(color) -> str:
    return "black" if sum(color) / 3 > 110 else "white"


def draw_plan(scene: Scene, ax, labels: str = "id") -> None:
    """Draw `scene` on a matplotlib axis; labels: "id", "category" or "none"."""
    from matplotlib.patches import Polygon, Rectangle

    for room in scene.rooms:
        x0, y0, x1, y1 = room.bounds
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, facecolor=_light(room.floor.color), edgecolor="none"))
        ax.text(x0 + 0.12, y1 - 0.12, room.name, ha="left", va="top", fontsize=8, style="italic", color="#333")
    for part in wall_parts(scene):
        if part.position[2] - part.size[2] / 2 < DOOR_HEIGHT - 0.01:  # skip the lintels over doors
            ax.add_patch(Polygon(part_footprint(part), closed=True, facecolor="#222", edgecolor="#222", linewidth=0.5))
    for obj in scene.objects:
        footprint = object_footprint(obj)
        color = tuple(c / 255 for c in obj.color)
        ax.add_patch(Polygon(footprint, closed=True, facecolor=color, edgecolor="#111", linewidth=0.6))
        front = (footprint[2] + footprint[3]) / 2  # the +y edge of the footprint is the front
        center = footprint.mean(axis=0)
        ax.plot([center[0], front[0]], [center[1], front[1]], color="#111", linewidth=0.5)
        if labels != "none":
            text = obj.id if labels == "id" else obj.category
            ax.text(center[0], center[1], text, ha="center", va="center", fontsize=5, color=_label_color(obj.color))
    x0, y0, x1, y1 = scene.bounds()
    ax.set_xlim(x0 - 0.3, x1 + 0.3)
    ax.set_ylim(y0 - 0.3, y1 + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def save_plan(scene: Scene, path: str | Path, dpi: int = 110, labels: str = "id") -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x0, y0, x1, y1 = scene.bounds()
    scale = 0.75
    fig, ax = plt.subplots(figsize=(max(4.0, (x1 - x0) * scale + 1.2), max(3.5, (y1 - y0) * scale + 1.0)))
    draw_plan(scene, ax, labels=labels)
    area = sum((r.bounds[2] - r.bounds[0]) * (r.bounds[3] - r.bounds[1]) for r in scene.rooms)
    ax.set_title(f"{scene.name}: {len(scene.rooms)} rooms, {area:.0f} m², {len(scene.objects)} objects", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path
