"""The pybullet adapter: one static body per part owner, camera rendering and ray casts.

Every world has its own pybullet client (p.DIRECT), so several worlds can live in one process;
every pybullet call passes `physicsClientId`. The agent is not a body: its collisions are
checked against the parts' footprints (`motion.py`), and a camera inside a body would see it.
So rays and renders can never hit the agent.

Rendering: by default OpenGL on a headless EGL context (`render_gl.py`, the same parts,
shading and textures); pybullet's ER_TINY_RENDERER (CPU) where no EGL context can be made or
when asked for (`renderers.py`), with shadows off (the shadow flag is sticky inside pybullet:
it is passed on every call). The instance mask holds body ids, one body per owner: floors
("floor:<room>"), walls ("wall:<n>") and each scene object. Both renderers use the same
intrinsics (`CameraConfig.intrinsics`, TinyRenderer's pixel centres). The ceiling is not a body:
`ceiling.py` draws it into every renderer's no-hit pixels (mask -1, finite depth), here, once.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
from typing import Iterable, Sequence, cast

import numpy as np
import pybullet as pb

from vlmnav_app.scenes.parts import Part
from vlmnav_app.types import Observation, Pose2D

from .camera import CameraConfig, camera_axes
from .ceiling import CeilingSettings, apply_ceiling, ceiling_height
from .renderers import notice_fallback, resolve_renderer
from .textures import TextureCache

MAX_RAYS_PER_BATCH = 16383  # pybullet's limit for rayTestBatch
MESH_CHUNK_TRIANGLES = 32768  # 98304 corners at most: under pybullet's 131072 vertices a shape
WELD_M = 1e-4


@dataclass(frozen=True)
class Lighting:
    """TinyRenderer's single directional light plus ambient. A light from above and slightly
    to one side shades the faces of boxes differently, so furniture reads as solid."""

    direction: tuple[float, float, float] = (0.45, 0.8, 1.0)  # towards the light, world frame
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.55
    diffuse: float = 0.5
    specular: float = 0.02


@dataclass(frozen=True)
class RayHits:
    """Result of a batch of ray casts. `body` is -1 and `fraction` 1.0 where nothing was hit."""

    body: np.ndarray  # (N,) int
    fraction: np.ndarray  # (N,) float, along from -> to
    position: np.ndarray  # (N, 3) hit points (the ray's end where nothing was hit)
    normal: np.ndarray  # (N, 3)

    @property
    def hit(self) -> np.ndarray:
        return self.body >= 0


@dataclass(frozen=True)
class Instance:
    body: int
    owner: str
    category: str


class PybulletWorld:
    """Static scene geometry in its own pybullet client.

    parts:     `vlmnav_app.scenes.parts.scene_parts(scene)`.
    camera:    the default camera for `render`.
    textures:  draw the materials' procedural textures (checker, stripes, wood, tiles).
    renderer:  "gl" (OpenGL via EGL, falls back to "tiny" with a notice), "tiny" (pybullet's
               TinyRenderer) or "egl" (pybullet's EGL plugin); None: the default
               (`renderers.py`). `self.renderer` names the one in use.
    ceiling:   how the ceiling is drawn into the no-hit pixels at the walls' height
               (`ceiling.py`); None: no ceiling (the renderers' raw output, for tests).
    """

    def __init__(
        self,
        parts: Sequence[Part],
        camera: CameraConfig | None = None,
        lighting: Lighting | None = None,
        textures: bool = True,
        renderer: str | None = None,
        ceiling: CeilingSettings | None = CeilingSettings(),
    ):
        self.parts = tuple(parts)
        self.ceiling = ceiling
        self.ceiling_height = ceiling_height(self.parts)
        self.camera = camera or CameraConfig()
        self.lighting = lighting or Lighting()
        self.renderer = resolve_renderer(renderer)
        self._gl = None
        if self.renderer == "gl" and not _gl_context_available():
            self.renderer = "tiny"
        self.client = pb.connect(pb.DIRECT)
        self._renderer_flag = pb.ER_TINY_RENDERER
        if self.renderer == "egl":
            self._enable_egl()
        # Only TinyRenderer draws pybullet's textures: the EGL plugin does not draw raw-vertex
        # meshes (textured boxes are, see textures.py) and GL draws its own.
        self._textures = TextureCache(self.client) if textures and self.renderer == "tiny" else None
        self.instances: dict[int, Instance] = {}
        for owner, owner_parts in _group_by_owner(self.parts).items():
            body = self._add_body(owner_parts)
            self.instances[body] = Instance(body, owner, owner_parts[0].category)
        self.instance_categories = {b: i.category for b, i in self.instances.items()}
        self.instance_names = {b: i.owner for b, i in self.instances.items()}
        self.body_of_owner = {i.owner: b for b, i in self.instances.items()}
        if self.renderer == "gl":
            from .render_gl import GLRenderer

            self._gl = GLRenderer(self.parts, self.body_of_owner, self.lighting, textures=textures)

    # ------------------------------------------------------------------ bodies
    def _add_body(self, parts: list[Part]) -> int:
        """One multi-link body: an empty base at the origin and one fixed link per part, so
        that each part keeps its own colour and the whole owner is one instance id. A mesh
        owner is one static body of its triangles instead."""
        if parts[0].shape == "mesh":
            return self._add_mesh_body(parts)
        collision, visual, positions, orientations = [], [], [], []
        for part in parts:
            collision.append(self._collision_shape(part))
            # GL draws the parts itself: pybullet's visual shapes are for TinyRenderer and the EGL
            # plugin only (30 of a bundled apartment's ~110 ms world)
            visual.append(-1 if self.renderer == "gl" else self._visual_shape(part))
            positions.append(part.position)
            orientations.append(pb.getQuaternionFromEuler((0.0, 0.0, part.yaw)))
        n = len(parts)
        body = pb.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=-1,
            basePosition=(0.0, 0.0, 0.0),
            linkMasses=[0.0] * n,
            linkCollisionShapeIndices=collision,
            linkVisualShapeIndices=visual,
            linkPositions=positions,
            linkOrientations=orientations,
            linkInertialFramePositions=[(0.0, 0.0, 0.0)] * n,
            linkInertialFrameOrientations=[(0.0, 0.0, 0.0, 1.0)] * n,
            linkParentIndices=[0] * n,
            linkJointTypes=[pb.JOINT_FIXED] * n,
            linkJointAxis=[(0.0, 0.0, 1.0)] * n,
            physicsClientId=self.client,
        )
        if self._textures is not None:
            for link, part in enumerate(parts):
                texture = self._textures.get(part)
                if texture is not None:
                    pb.changeVisualShape(
                        body, link, textureUniqueId=texture, physicsClientId=self.client
                    )
        return body

    def _add_mesh_body(self, parts: list[Part]) -> int:
        """A static concave triangle mesh (GEOM_FORCE_CONCAVE_TRIMESH: exact rays, no hull),
        one fixed link per MESH_CHUNK_TRIANGLES (pybullet refuses a shape of more than 131072
        vertices), with the owner's mean colour as its visual (TinyRenderer's; GL draws the
        real colours)."""
        positions = np.concatenate([p.mesh.soup.positions for p in parts]).astype(float)
        collision, visual = [], []
        for lo in range(0, len(positions), MESH_CHUNK_TRIANGLES):
            vertices, indices = _welded(positions[lo : lo + MESH_CHUNK_TRIANGLES].reshape(-1, 3))
            kw = dict(vertices=vertices, indices=indices, physicsClientId=self.client)
            collision.append(pb.createCollisionShape(pb.GEOM_MESH, flags=pb.GEOM_FORCE_CONCAVE_TRIMESH, **kw))
            visual.append(-1 if self.renderer == "gl" else pb.createVisualShape(
                pb.GEOM_MESH, rgbaColor=(*parts[0].color, 1.0), specularColor=(0.0, 0.0, 0.0), **kw))
        n = len(collision)
        return pb.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1, basePosition=(0.0, 0.0, 0.0),
            linkMasses=[0.0] * n, linkCollisionShapeIndices=collision, linkVisualShapeIndices=visual,
            linkPositions=[(0.0, 0.0, 0.0)] * n, linkOrientations=[(0.0, 0.0, 0.0, 1.0)] * n,
            linkInertialFramePositions=[(0.0, 0.0, 0.0)] * n, linkInertialFrameOrientations=[(0.0, 0.0, 0.0, 1.0)] * n,
            linkParentIndices=[0] * n, linkJointTypes=[pb.JOINT_FIXED] * n, linkJointAxis=[(0.0, 0.0, 1.0)] * n,
            physicsClientId=self.client)

    def _collision_shape(self, part: Part) -> int:
        sx, sy, sz = part.size
        if part.shape == "box":
            kw = dict(shapeType=pb.GEOM_BOX, halfExtents=(sx / 2, sy / 2, sz / 2))
        elif part.shape == "cylinder":
            kw = dict(shapeType=pb.GEOM_CYLINDER, radius=sx / 2, height=sz)
        elif part.shape == "sphere":
            kw = dict(shapeType=pb.GEOM_SPHERE, radius=sx / 2)
        else:
            raise ValueError(f"unknown part shape {part.shape!r}")
        return pb.createCollisionShape(**kw, physicsClientId=self.client)

    def _visual_shape(self, part: Part) -> int:
        sx, sy, sz = part.size
        rgba = (*part.color, 1.0)
        common = dict(rgbaColor=rgba, specularColor=(0.0, 0.0, 0.0), physicsClientId=self.client)
        if part.shape == "box":
            if self._textures is not None and self._textures.supports(part):
                return self._textures.textured_box(part, common)
            return pb.createVisualShape(pb.GEOM_BOX, halfExtents=(sx / 2, sy / 2, sz / 2), **common)
        if part.shape == "cylinder":
            return pb.createVisualShape(pb.GEOM_CYLINDER, radius=sx / 2, length=sz, **common)
        if part.shape == "sphere":
            return pb.createVisualShape(pb.GEOM_SPHERE, radius=sx / 2, **common)
        raise ValueError(f"unknown part shape {part.shape!r}")

    def _enable_egl(self) -> None:
        import importlib.machinery
        import pkgutil

        egl = pkgutil.get_loader("eglRenderer")
        plugin = -1
        if egl is not None:
            # eglRenderer is a compiled module: its loader is an ExtensionFileLoader, which names its file
            path = cast(importlib.machinery.ExtensionFileLoader, egl).get_filename()
            plugin = pb.loadPlugin(path, "_eglRendererPlugin", physicsClientId=self.client)
        if plugin < 0:
            plugin = pb.loadPlugin("eglRendererPlugin", physicsClientId=self.client)
        if plugin < 0:
            raise RuntimeError("pybullet's EGL renderer plugin could not be loaded")
        self._renderer_flag = pb.ER_BULLET_HARDWARE_OPENGL
        self.renderer = "egl"

    # --------------------------------------------------------------- rendering
    def render(self, pose: Pose2D, camera: CameraConfig | None = None) -> Observation:
        """RGB, metric depth and instance mask from the agent's camera. Pixels that hit no body
        have mask -1; they show the ceiling (finite depth) where their ray rises to it, else
        background (depth inf)."""
        camera = camera or self.camera
        if self._gl is not None:
            rgb, depth, mask = self._gl.render(camera, camera.cam_to_world(pose))
            return self._observation(pose, camera, rgb, depth, mask)
        view, projection = self._matrices(pose, camera)
        light = self.lighting
        _, _, rgba, depth_buffer, seg = pb.getCameraImage(
            camera.width,
            camera.height,
            viewMatrix=view,
            projectionMatrix=projection,
            shadow=0,
            lightDirection=light.direction,
            lightColor=light.color,
            lightAmbientCoeff=light.ambient,
            lightDiffuseCoeff=light.diffuse,
            lightSpecularCoeff=light.specular,
            renderer=self._renderer_flag,
            physicsClientId=self.client,
        )
        shape = (camera.height, camera.width)
        rgb = np.ascontiguousarray(np.reshape(rgba, (*shape, 4))[:, :, :3], dtype=np.uint8)
        mask = np.reshape(seg, shape).astype(np.int32)
        depth = _metric_depth(np.reshape(depth_buffer, shape), camera.near, camera.far)
        depth[mask < 0] = np.inf
        return self._observation(pose, camera, rgb, depth, mask)

    def _observation(self, pose: Pose2D, camera: CameraConfig, rgb, depth, mask) -> Observation:
        intrinsics, cam_to_world = self.intrinsics(camera), camera.cam_to_world(pose)
        if self.ceiling is not None and self.ceiling_height is not None:
            apply_ceiling(rgb, depth, mask, intrinsics, cam_to_world, self.ceiling_height, camera.far, self.ceiling)
        return Observation(
            rgb=rgb,
            depth=depth,
            instance_mask=mask,
            instance_categories=self.instance_categories,
            instance_names=self.instance_names,
            pose=pose,
            intrinsics=intrinsics,
            cam_to_world=cam_to_world,
        )

    def intrinsics(self, camera: CameraConfig | None = None):
        camera = camera or self.camera
        intrinsics = camera.intrinsics()
        if self.renderer == "egl":  # pybullet's EGL plugin rasterises at the usual +0.5 centres
            from dataclasses import replace

            intrinsics = replace(intrinsics, cx=camera.width / 2 - 0.5, cy=camera.height / 2 - 0.5)
        return intrinsics

    @staticmethod
    def _matrices(pose: Pose2D, camera: CameraConfig):
        axes = camera_axes(pose.yaw, camera.pitch_rad)
        eye = np.array([pose.x, pose.y, camera.height_m])
        view = pb.computeViewMatrix(
            cameraEyePosition=eye.tolist(),
            cameraTargetPosition=(eye + axes.forward).tolist(),
            cameraUpVector=(-axes.down).tolist(),
        )
        projection = pb.computeProjectionMatrixFOV(
            fov=camera.vfov_deg, aspect=camera.width / camera.height, nearVal=camera.near, farVal=camera.far
        )
        return view, projection

    # -------------------------------------------------------------------- rays
    def cast_rays(self, starts: np.ndarray, ends: np.ndarray) -> RayHits:
        """Cast rays from `starts` to `ends` ((N, 3) each), in batches of pybullet's limit.
        A ray that starts inside a solid does not hit that solid (pybullet's behaviour)."""
        starts = np.asarray(starts, dtype=float).reshape(-1, 3)
        ends = np.asarray(ends, dtype=float).reshape(-1, 3)
        n = len(starts)
        body = np.full(n, -1, dtype=np.int64)
        fraction = np.ones(n)
        position = ends.copy()
        normal = np.zeros((n, 3))
        for lo in range(0, n, MAX_RAYS_PER_BATCH):
            hi = min(n, lo + MAX_RAYS_PER_BATCH)
            results = pb.rayTestBatch(
                starts[lo:hi].tolist(), ends[lo:hi].tolist(), physicsClientId=self.client
            )
            for i, (uid, _link, frac, pos, nrm) in enumerate(results, start=lo):
                if uid >= 0:
                    body[i], fraction[i], position[i], normal[i] = uid, frac, pos, nrm
        return RayHits(body=body, fraction=fraction, position=position, normal=normal)

    def close(self) -> None:
        if self._gl is not None:
            self._gl.close()
            self._gl = None
        if self.client is not None and pb.isConnected(physicsClientId=self.client):
            pb.disconnect(physicsClientId=self.client)
        if self._textures is not None:
            self._textures.close()
        self.client = None

    def __enter__(self) -> "PybulletWorld":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass


def _gl_context_available() -> bool:
    from .render_gl import GLUnavailable, shared_context

    try:
        shared_context()
        return True
    except GLUnavailable as error:
        notice_fallback(str(error))
        return False


def _group_by_owner(parts: Iterable[Part]) -> dict[str, list[Part]]:
    groups: dict[str, list[Part]] = defaultdict(list)
    for part in parts:
        groups[part.owner].append(part)
    return dict(groups)


def _welded(positions: np.ndarray) -> tuple[list, list]:
    """Corner positions (3N, 3) -> pybullet's vertex and index lists, corners at the same
    tenth of a millimetre shared: handing pybullet Python lists is most of a scan's cost, and
    a scan's corners are shared by six triangles. One sort of one integer key per corner (a sort
    of coordinate rows took seconds)."""
    quantised = np.rint(positions / WELD_M).astype(np.int64)
    quantised -= quantised.min(axis=0)
    key = (quantised[:, 0] << 42) | (quantised[:, 1] << 21) | quantised[:, 2]
    if quantised.max() >= 1 << 21:  # over 200 m across: nothing to gain, keep them apart
        return positions.tolist(), list(range(len(positions)))
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    return positions[first].tolist(), inverse.ravel().tolist()


def _metric_depth(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """OpenGL depth buffer (0..1) -> distance along the optical axis."""
    d = buffer.astype(np.float64)
    return (far * near / (far - (far - near) * d)).astype(np.float32)
