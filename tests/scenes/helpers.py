"""A small valid scene to mutate in tests, and a way to run the real CLI."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

from vlmnav_app.scenes.layout import DoorRequest, build_walls

REPO = Path(__file__).resolve().parents[2]


def two_rooms() -> dict:
    """A living room (4 x 3 m) and a bedroom (3 x 3 m) joined by a 0.9 m door."""
    rooms = [
        {"id": "living", "type": "living_room", "bounds": [0, 0, 4, 3], "floor": {"color": [150, 110, 70], "texture": "wood"}},
        {"id": "bedroom", "type": "bedroom", "bounds": [4, 0, 7, 3], "floor": {"color": [200, 185, 160]}},
    ]
    walls = build_walls(rooms, [DoorRequest("living", "bedroom", 0.9, 1.5)])
    objects = [
        {"id": "sofa_1", "category": "sofa", "room": "living", "position": [2.0, 0.52], "yaw_deg": 0,
         "size": [2.0, 0.9, 0.85], "color": [128, 128, 128], "description": "A grey sofa."},
        {"id": "bed_1", "category": "bed", "room": "bedroom", "position": [5.5, 1.9], "yaw_deg": 180,
         "size": [1.6, 2.05, 1.0], "color": [40, 80, 190], "description": "A blue bed."},
        {"id": "chair_1", "category": "chair", "room": "living", "position": [3.5, 2.6], "yaw_deg": 180,
         "size": [0.45, 0.5, 0.9], "color": [190, 40, 40], "description": "A red chair."},
    ]
    return {"version": 1, "name": "two_rooms", "rooms": rooms, "walls": walls, "objects": objects}


def mutated(change) -> dict:
    data = copy.deepcopy(two_rooms())
    change(data)
    return data


def run_cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """The real command line, in a fresh interpreter (as a user runs it)."""
    return subprocess.run(
        [sys.executable, "-m", "vlmnav_app", *args], capture_output=True, text=True, cwd=cwd or REPO, timeout=120
    )
