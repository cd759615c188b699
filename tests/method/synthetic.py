"""The method's synthetic renderer (vlmnav_app.method.synthetic), re-exported for the tests."""

from vlmnav_app.method.synthetic import *  # noqa: F401,F403
from vlmnav_app.method.synthetic import Box, Scene, corridor, demo_room, intrinsics, open_floor, render, room_corner, wall_x, wall_y  # noqa: F401
