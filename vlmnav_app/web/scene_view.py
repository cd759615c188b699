"""The console's 3D view: scene meshes, the agent (body, camera frustum with its current image,
trajectory), the candidate actions as numbered arrows on the floor, the goal on request, and
"follow agent" for the clients' cameras.

Everything goes into `server.scene`, which all tabs share; a late tab gets it replayed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Sequence

import numpy as np
import viser
import viser.transforms as vtf

from vlmnav_app.scenes.meshes import scene_mesh
from vlmnav_app.scenes.schema import Scene

from .images import fit_width
from .scene_glb import shaded_glb
from .view_state import CandidateView

if TYPE_CHECKING:  # the simulator's result type only: the view imports no pybullet
    from vlmnav_app.sim.world import RayHits

AGENT_COLOR = (40, 110, 220)
TRAJECTORY_COLOR = (30, 90, 200)
CANDIDATE_COLOR = (220, 40, 40)
VLM_CHOICE_COLOR = (250, 190, 20)
GOAL_COLOR = (20, 200, 90)
AGENT_FILL_LIGHT = 1.5  # hemisphere light; it shades only the agent, arrows and goal boxes
FRUSTUM_IMAGE_WIDTH = 192  # pixels
# The frustum's depth: 0.15 m in the open, shorter where its far face would reach into a wall
# (frustum_scale casts rays to the face). With the default 131 deg lens the face is 0.66 m wide,
# so beside a wall a fixed depth put its corners through it; a depth that always fits inside the
# agent's radius (6 cm) hid it inside the agent's body.
FRUSTUM_MAX_SCALE_M = 0.15
FRUSTUM_WALL_GAP = 0.85  # of the free fraction: the face stops short of the wall
FRUSTUM_MIN_FRACTION = 0.15  # never shrunk below this part of the full depth
FLOOR_Z = 0.04  # draw floor overlays just above the floor so they are not z-fighting
LABEL_Z = 0.15  # a candidate's number floats this high above its arrow's tip
# Two numbers closer than this (a PIVOT "VLM" sample beside "2") are read as one: the later one
# moves back along its own arrow until it is this far from every other, else it is raised.
LABEL_MIN_GAP_M = 0.35
LABEL_STEP_M = 0.1
# The initial camera: high above the scene, looking down steeply, so that walls (2.5 m) hide
# little of the floor; the old 60 deg view from one side put the agent behind a wall.
CAMERA_BACK = 0.3  # of the scene's extent, towards -y
CAMERA_HEIGHT = 1.6  # of the scene's extent


@dataclass(frozen=True)
class AgentShape:
    radius: float = 0.17
    height: float = 1.5


def frustum_corners(cam_to_world: np.ndarray, vfov: float, aspect: float, scale: float) -> np.ndarray:
    """The far face's four corners in the world, as viser's client draws a frustum (OpenCV
    camera axes; half-height tan(fov / 2), half-width that times the aspect, depth 1; scaled)."""
    y = math.tan(vfov / 2.0)
    x = y * aspect
    corners = np.array([(sx * x, sy * y, 1.0) for sx in (-1, 1) for sy in (-1, 1)]) * scale
    return corners @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


def _grown(size: tuple[float, float, float], margin: float) -> tuple[float, float, float]:
    return size[0] + margin, size[1] + margin, size[2] + margin


def frustum_scale(cam_to_world: np.ndarray, vfov: float, aspect: float, cast_rays=None) -> float:
    """FRUSTUM_MAX_SCALE_M, or less where rays from the camera to the far face's corners, edge
    midpoints and centre hit something first (`cast_rays(starts, ends)`: the simulator's)."""
    if cast_rays is None:
        return FRUSTUM_MAX_SCALE_M
    corners = frustum_corners(cam_to_world, vfov, aspect, FRUSTUM_MAX_SCALE_M)
    ring = np.vstack([corners, (corners[[0, 1, 3, 2]] + corners[[1, 3, 2, 0]]) / 2, corners.mean(axis=0)[None]])
    hits = cast_rays(np.repeat(cam_to_world[None, :3, 3], len(ring), axis=0), ring)
    if not hits.hit.any():
        return FRUSTUM_MAX_SCALE_M
    free = float(hits.fraction[hits.hit].min())
    return FRUSTUM_MAX_SCALE_M * max(FRUSTUM_MIN_FRACTION, FRUSTUM_WALL_GAP * free)


def as_drawn(colors) -> np.ndarray:
    """sRGB colours (uint8) as viser 1.1.1 must be given them for arrows: it draws arrow colours
    as linear RGB, so an sRGB red shows pink; converted here it shows as named (seen in
    Chromium). Boxes, cylinders and single-colour lines take sRGB as they are."""
    c = np.asarray(colors, dtype=np.float64) / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return np.rint(255.0 * linear).astype(np.uint8)


def _floor_segment(pose: tuple[float, float, float], candidate: CandidateView) -> np.ndarray:
    """(2, 3) start and end on the floor of a candidate's arrow (turn-around: 0.5 m back)."""
    x, y, yaw = pose
    heading = yaw + candidate.theta
    length = candidate.r if candidate.r > 0 else 0.5
    direction = np.array([math.cos(heading), math.sin(heading), 0.0])
    origin = np.array([x, y, FLOOR_Z])
    return np.stack([origin + 0.2 * direction, origin + length * direction])


@functools.lru_cache(maxsize=4)
def scene_glb(scene: Scene) -> bytes:
    """The scene's parts (the same ones the simulator uses) as one pre-shaded, unlit GLB.
    Cached: scenes are immutable and building it takes ~0.5 s."""
    return shaded_glb(scene_mesh(scene, cut_ceiling=True))  # a mesh home's ceiling hides the view


def label_positions(segments: np.ndarray) -> np.ndarray:
    """Where each arrow's number goes: above its tip, or moved back along its own arrow (then
    raised) until it is LABEL_MIN_GAP_M from the numbers placed before it."""
    placed: list[np.ndarray] = []
    for start, end in segments:
        direction = start - end
        length = float(np.linalg.norm(direction))
        direction = direction / length if length > 0 else direction
        point = end + np.array([0.0, 0.0, LABEL_Z], np.float32)
        back = 0.0
        while placed and min(float(np.linalg.norm(point - p)) for p in placed) < LABEL_MIN_GAP_M:
            back += LABEL_STEP_M
            if back <= length - LABEL_STEP_M:
                point = end + back * direction + np.array([0.0, 0.0, LABEL_Z], np.float32)
            else:
                point = point + np.array([0.0, 0.0, LABEL_STEP_M], np.float32)
        placed.append(point.astype(np.float32))
    return np.array(placed, np.float32).reshape(-1, 3)


class SceneView:
    """Owns every node the console puts into the shared 3D scene."""

    def __init__(self, server: viser.ViserServer, agent: AgentShape = AgentShape()):
        self.server = server
        self.agent_shape = agent
        self._arrows: viser.ArrowsHandle | None = None
        self._labels: list = []
        self._goal_nodes: list = []
        self._scene_node: viser.GlbHandle | None = None
        self._trajectory: viser.LineSegmentsHandle | None = None
        self.follow = False
        # cast_rays(starts, ends) -> RayHits of the simulated world, set by the app: the frustum
        # is shortened where it would reach into a wall (frustum_scale).
        self.cast_rays: Callable[[np.ndarray, np.ndarray], RayHits] | None = None
        server.scene.set_up_direction("+z")
        # No HDRI environment map and no shadow maps: in software WebGL (headless browsers,
        # machines without a GPU) the environment's pre-filtering stalls the page for 10-20 s
        # and shadows cost a third of a core. The scene itself is unlit with its light baked in
        # (scene_glb.py); viser's default lights shade only the agent and the arrows.
        server.scene.configure_environment_map(None)
        server.scene.configure_default_lights(enabled=True, cast_shadow=False)
        # The default lights come from above: a sky/ground fill shows the sides of the body.
        server.scene.add_light_hemisphere("/lights/fill", intensity=AGENT_FILL_LIGHT)
        self._body = server.scene.add_cylinder(
            "/agent/body", radius=agent.radius, height=agent.height, color=AGENT_COLOR,
            position=(0.0, 0.0, agent.height / 2), opacity=0.85,
        )
        self._heading = server.scene.add_arrows(
            "/agent/heading", points=np.array([[[0, 0, FLOOR_Z], [0.45, 0, FLOOR_Z]]]),
            colors=as_drawn(AGENT_COLOR), shaft_radius=0.025, head_radius=0.06, head_length=0.12,
        )
        self._frustum: viser.CameraFrustumHandle | None = None

    # -- scene -----------------------------------------------------------------------------

    def show_scene(self, scene: Scene) -> None:
        """(Re)load the scene meshes and frame the initial camera on the scene."""
        if self._scene_node is not None:
            self._scene_node.remove()
        self._scene_node = self.server.scene.add_glb("/scene", scene_glb(scene))
        x0, y0, x1, y1 = scene.bounds()
        centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
        extent = max(x1 - x0, y1 - y0)
        position = centre + np.array([0.0, -CAMERA_BACK * extent, CAMERA_HEIGHT * extent])
        self.server.initial_camera.look_at = centre
        self.server.initial_camera.position = position
        self.server.initial_camera.up = (0.0, 0.0, 1.0)
        # Tabs already open keep their camera otherwise: a new scene would be cut off.
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.up_direction = (0.0, 0.0, 1.0)
                client.camera.position = position
                client.camera.look_at = centre
        self.clear_candidates()
        self.show_goal([], "")

    # -- agent -----------------------------------------------------------------------------

    def show_body(self, pose: tuple[float, float, float]) -> None:
        """The body and its heading arrow only (a replay has no live camera for the frustum)."""
        x, y, yaw = pose
        self._body.position = (x, y, self.agent_shape.height / 2)
        self._heading.position = (x, y, 0.0)
        self._heading.wxyz = vtf.SO3.from_z_radians(yaw).wxyz

    def show_agent(self, pose: tuple[float, float, float], cam_to_world: np.ndarray,
                   vfov: float, aspect: float, image: np.ndarray | None) -> None:
        self.show_body(pose)
        wxyz = vtf.SO3.from_matrix(cam_to_world[:3, :3]).wxyz
        position = cam_to_world[:3, 3]
        if image is not None:
            image = fit_width(image, FRUSTUM_IMAGE_WIDTH)  # a small texture on a small frustum
        scale = frustum_scale(cam_to_world, vfov, aspect, self.cast_rays)
        if self._frustum is None:
            self._frustum = self.server.scene.add_camera_frustum(
                "/agent/camera", fov=vfov, aspect=aspect, scale=scale, color=AGENT_COLOR,
                image=image, format="jpeg", jpeg_quality=70, wxyz=wxyz, position=position,
            )
        else:
            self._frustum.wxyz, self._frustum.position = wxyz, position
            if (self._frustum.fov, self._frustum.aspect, self._frustum.scale) != (vfov, aspect, scale):
                self._frustum.fov, self._frustum.aspect, self._frustum.scale = vfov, aspect, scale  # another camera
            if image is not None:
                self._frustum.image = image

    def show_trajectory(self, points: Sequence[tuple[float, float]]) -> None:
        """The path so far as floor line segments (one node, updated in place)."""
        if len(points) < 2:
            if self._trajectory is not None:
                self._trajectory.visible = False
            return
        xyz = np.array([[px, py, FLOOR_Z] for px, py in points], dtype=np.float32)
        segments = np.stack([xyz[:-1], xyz[1:]], axis=1)
        if self._trajectory is None:
            self._trajectory = self.server.scene.add_line_segments(
                "/trajectory", points=segments, colors=TRAJECTORY_COLOR, thickness=0.04,
            )
        else:
            self._trajectory.points = segments
            # One colour, not one per vertex: viser draws per-vertex line colours washed out.
            self._trajectory.colors = np.array(TRAJECTORY_COLOR, np.uint8)
            self._trajectory.visible = True

    # -- candidates ------------------------------------------------------------------------

    def clear_candidates(self) -> None:
        self.show_candidates((0.0, 0.0, 0.0), (), None)

    def show_candidates(self, pose: tuple[float, float, float], candidates: Sequence[CandidateView],
                        vlm_action: CandidateView | None) -> None:
        """Arrows on the floor from the agent to each candidate's endpoint (turn-around: a
        short arrow backwards), red, the VLM's choice yellow, each with its number. A VLM choice
        that is not among the candidates (PIVOT's final samples) gets its own yellow arrow
        labelled "VLM". One arrows node and a pool of labels, updated in place each step (fewer
        scene messages than removing and re-adding nodes)."""
        shown = [(c, VLM_CHOICE_COLOR if c == vlm_action else CANDIDATE_COLOR, str(c.number)) for c in candidates]
        if vlm_action is not None and vlm_action not in candidates:
            shown.append((vlm_action, VLM_CHOICE_COLOR, "VLM"))
        if not shown:
            if self._arrows is not None:
                self._arrows.visible = False
            for label in self._labels:
                label.visible = False
            return
        segments = np.array([_floor_segment(pose, c) for c, _, _ in shown], dtype=np.float32)
        colors = as_drawn([color for _, color, _ in shown])
        if self._arrows is None:
            self._arrows = self.server.scene.add_arrows(
                "/candidates/arrows", points=segments, colors=colors,
                shaft_radius=0.03, head_radius=0.08, head_length=0.15,
            )
        else:
            self._arrows.points, self._arrows.colors, self._arrows.visible = segments, colors, True
        while len(self._labels) < len(shown):
            # depth_test: a wall between the camera and a number hides it (the numbers were drawn
            # over everything, so they seemed to float in the next room).
            self._labels.append(self.server.scene.add_label(
                f"/candidates/label_{len(self._labels)}", "", anchor="center-center", font_screen_scale=1.4,
                depth_test=True,
            ))
        positions = label_positions(segments)
        for index, label in enumerate(self._labels):
            if index < len(shown):
                label.text = shown[index][2]
                label.position = positions[index]
                label.visible = True
            else:
                label.visible = False

    # -- goal ------------------------------------------------------------------------------

    def show_goal(self, boxes: Sequence[tuple[tuple[float, float, float], tuple[float, float, float], float]],
                  label: str) -> None:
        """Wireframe boxes (centre, size, yaw) around the goal instances, with a label; an
        empty list hides the goal."""
        for node in self._goal_nodes:
            node.remove()
        self._goal_nodes = []
        for index, (centre, size, yaw) in enumerate(boxes):
            self._goal_nodes.append(self.server.scene.add_box(
                f"/goal/{index}/box", dimensions=_grown(size, 0.1), color=GOAL_COLOR,
                wireframe=True, position=centre, wxyz=vtf.SO3.from_z_radians(yaw).wxyz,
            ))
            self._goal_nodes.append(self.server.scene.add_label(
                f"/goal/{index}/label", f"GOAL: {label}",
                position=(centre[0], centre[1], centre[2] + size[2] / 2 + 0.3), anchor="bottom-center",
            ))

    # -- clients' cameras ------------------------------------------------------------------

    def follow_agent(self, pose: tuple[float, float, float], distance: float = 2.2, height: float = 4.5) -> None:
        """Put every client's camera behind the agent and above the walls (2.5 m), looking
        down ahead of it: low chase cameras end up inside walls in small rooms."""
        x, y, yaw = pose
        forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        position = np.array([x, y, height]) - distance * forward
        look_at = np.array([x, y, 0.3]) + 1.0 * forward
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.up_direction = (0.0, 0.0, 1.0)
                client.camera.position = position
                client.camera.look_at = look_at
