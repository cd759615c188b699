"""`NavEnv`: the simulator the core steps, with Gymnasium's reset/step shape.

    env = NavEnv(scene, camera=CameraConfig(), allow_slide=True, success_distance=1.0)
    obs, info = env.reset(seed=0, goal=Goal.of_category("sofa"))
    obs, reward, terminated, truncated, info = env.step(PolarAction(theta, r))

Observations are `vlmnav_app.types.Observation` objects (their arrays are what
`observation_space` describes). Actions are `PolarAction`s, or array-likes (theta, r[, stop])
as `action_space` describes. `reward` is the geodesic progress towards the goal in metres
(0 without a goal); a stop terminates. The simulator keeps no measures: path length, steps,
success and the step budget are the core's (core/measures, core/stepper.py), and what satisfies
a goal is scenes/goals.goal_instances. Same scene, seed and actions give the same poses and images.

This is not a `gymnasium.Env` (its observations are dataclasses, its goals typed objects): the
registered Gymnasium environments, `vlmnav/ObjectNav-v0` and `vlmnav/GOAT-v0`, wrap it
(vlmnav_app/gym_env.py, docs/SIMULATOR.md).
"""

from __future__ import annotations

import functools
import math
from dataclasses import astuple
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from vlmnav_app.defaults import SUCCESS_DISTANCE_M
from vlmnav_app.errors import UserError
from vlmnav_app.scenes.goals import goal_instances
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.scenes.schema import Scene
from vlmnav_app.types import Goal, Observation, PolarAction, Pose2D

from .camera import CameraConfig
from .motion import AgentBody, AgentConfig, MoveResult
from .occupancy import DEFAULT_CELL_M, GeodesicField, OccupancyGrid
from .regions import RegionConfig, SuccessRegions
from .scene_maps import MapKey, SceneMaps
from .world import PybulletWorld

MIN_START_DISTANCE_M = 1.0  # sampled starts are at least this far (geodesic) from the goal
MAX_MOVE_M = 10.0  # the action space's bound on r (a move is clipped by collisions long before)


class NavEnv:
    """One scene, one agent, one camera."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scene: Scene,
        camera: CameraConfig | None = None,
        allow_slide: bool = True,
        success_distance: float = SUCCESS_DISTANCE_M,
        agent: AgentConfig | None = None,
        cell_m: float = DEFAULT_CELL_M,
        textures: bool = True,
        renderer: str | None = None,
        render_mode: str | None = None,
        maps=None,
        world: PybulletWorld | None = None,
    ):
        """`maps`: the scene's shared `SceneMaps` (default: the process's for this scene).
        `world`: a world of this scene to share (its geometry is static and rendering and ray
        casts depend only on the pose asked for, so several envs, one per episode in flight, can
        use one world); the env then leaves closing it to whoever built it."""
        if not success_distance > 0:
            raise UserError(f"success_distance must be positive, got {success_distance}")
        self.scene = scene
        self.camera = camera or CameraConfig()
        self.allow_slide = allow_slide
        self.success_distance = float(success_distance)
        self.agent = agent or AgentConfig()
        self.render_mode = render_mode
        self.parts = scene_parts(scene)
        self._owns_world = world is None
        self.world = world or PybulletWorld(self.parts, camera=self.camera, textures=textures, renderer=renderer)
        self.body = AgentBody(self.parts, self.agent)
        self._cell_m = cell_m
        self._occupancy: OccupancyGrid | None = None
        self._regions: SuccessRegions | None = None
        # What depends only on the scene, shared with every env of the same scene (scene_maps.py)
        self.maps = maps if maps is not None else SceneMaps.for_scene(scene)
        self._map_key = MapKey(cell_m=float(cell_m), agent=astuple(self.agent),
                               success_distance_m=self.success_distance, eye_height_m=self.camera.height_m)
        self.observation_space = _observation_space(self.camera.height, self.camera.width)
        self.action_space = action_space()
        self.pose: Pose2D | None = None
        self.goal: Goal | None = None
        self.last_observation: Observation | None = None
        self._np_random: np.random.Generator | None = None

    @property
    def np_random(self) -> np.random.Generator:
        """The generator of sampled starts, seeded by reset(seed=...) as gymnasium.Env seeds it."""
        if self._np_random is None:
            self._np_random, _ = seeding.np_random()
        return self._np_random

    # ------------------------------------------------------------ cached maps
    @property
    def occupancy(self) -> OccupancyGrid:
        """Navigable cells for the agent's cylinder (obstacles inflated by its radius)."""
        if self._occupancy is None:
            self._occupancy = self.maps.occupancy(self._map_key, self._build_occupancy)
        return self._occupancy

    def _build_occupancy(self, clearance: np.ndarray | None = None) -> OccupancyGrid:
        """The grid, from a cached clearance when the scene maps hold one (scene_maps.py)."""
        return OccupancyGrid(self.parts, self.agent, cell_m=self._cell_m, clearance=clearance)

    @property
    def regions(self) -> SuccessRegions:
        if self._regions is None:
            config = RegionConfig(success_distance_m=self.success_distance, eye_height_m=self.camera.height_m)
            self._regions = SuccessRegions(self.world, self.occupancy, config)
            self._regions._cache = self.maps.region_cache(self._map_key)  # masks shared per scene
        return self._regions

    def goal_instances(self, goal: Goal) -> list[str]:
        """The ids of the objects that satisfy a goal (the one rule: scenes/goals.goal_instances),
        or a one-line UserError saying why none does."""
        known = set(self.regions.instance_ids())
        instances = [obj.id for obj in goal_instances(self.scene, goal) if obj.id in known]
        if instances:
            return instances
        if goal.kind == "object":
            raise UserError(f"scene {self.scene.name!r} has no {goal.category or goal.text!r} to navigate to")
        if not goal.instance_id:
            raise UserError(f"a {goal.kind} goal needs the instance_id of its object")
        raise UserError(f"scene {self.scene.name!r} has no object {goal.instance_id!r}")

    def object_distance(self, goal: Goal, x: float, y: float) -> float:
        """Straight-line metres from (x, y) to the nearest object that satisfies the goal
        (its floor footprint); UserError when none does."""
        return min(self.regions.footprint_distance(i, x, y) for i in self.goal_instances(goal))

    def goal_field(self, goal: Goal) -> GeodesicField:
        """Geodesic distance to the goal's success region (cached per goal)."""
        instances = tuple(sorted(self.goal_instances(goal)))
        return self.maps.field(
            self._map_key, instances, lambda: GeodesicField.to_region(self.occupancy, self.regions.union(instances))
        )

    # ---------------------------------------------------------------- episode
    def reset(
        self,
        *,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
        start: Pose2D | None = None,
        goal: Goal | None = None,
    ) -> tuple[Observation, dict[str, Any]]:
        """Start an episode. `start` / `goal` may also come in `options` (Gymnasium style).
        Without a start, one is drawn from the seeded generator: navigable and, with a goal,
        reachable from and at least MIN_START_DISTANCE_M away from its success region."""
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        options = options or {}
        start = start or options.get("start")
        goal = goal or options.get("goal")
        self.goal = goal
        field = self.goal_field(goal) if goal is not None else None
        if start is None:
            start = self._sample_start(field)
        elif not self.body.is_free(start.x, start.y):
            raise UserError(f"start pose ({start.x:.2f}, {start.y:.2f}) is inside an obstacle or off the floor")
        self.pose = start
        obs = self._observe()
        return obs, self._info(MoveResult(start, False, 0.0))

    def set_goal(self, goal: Goal | None) -> dict[str, Any]:
        """Switch to a new goal without moving (GOAT's subtasks)."""
        pose = self._require_reset()
        self.goal = goal
        if goal is not None:
            self.goal_field(goal)
        return self._info(MoveResult(pose, False, 0.0))

    def step(self, action) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        pose = self._require_reset()
        action = as_polar_action(action)
        if not (math.isfinite(action.theta) and math.isfinite(action.r) and action.r >= 0):
            raise UserError(f"an action needs a finite theta and r >= 0, got theta={action.theta} r={action.r}")
        before = self._distance_to_goal()
        if action.stop:
            result = MoveResult(pose, False, 0.0)
        else:
            result = self.body.move(pose, action.theta, action.r, allow_slide=self.allow_slide)
            self.pose = result.pose
        obs = self._observe()
        after = self._distance_to_goal()
        reward = 0.0
        if before is not None and after is not None and math.isfinite(before) and math.isfinite(after):
            reward = before - after
        return obs, float(reward), bool(action.stop), False, self._info(result)

    def dry_run_move(self, pose: Pose2D, theta: float, r: float) -> MoveResult:
        """Where the collision-checked move (this episode's sliding setting) from `pose` would
        end, changing nothing: no pose or render; the pybullet world is
        not touched (the body's motion is numpy over the static footprints). Privileged ground
        truth for the oracle (`OracleBackend.set_ground_truth(field, env.dry_run_move)`)."""
        return self.body.move(pose, theta, r, allow_slide=self.allow_slide)

    def render_pose(self, pose: Pose2D, camera: CameraConfig | None = None) -> Observation:
        """The observation a camera (default: the env's) would give at `pose`, changing nothing:
        the agent does not move and `last_observation` stays. Lets a teaching view re-render the
        same pose with another field of view or resolution (vlmnav_app/lab)."""
        return self.world.render(pose, camera or self.camera)

    def render(self):
        if self.render_mode == "rgb_array" and self.last_observation is not None:
            return self.last_observation.rgb
        return None

    def close(self) -> None:
        self.maps.save()  # what this env computed goes to the disk cache for later builds and runs
        if self._owns_world:
            self.world.close()

    # -------------------------------------------------------------- internals
    def _require_reset(self) -> Pose2D:
        """The agent's pose; reset() sets it, and every internal below runs after reset()."""
        if self.pose is None:
            raise RuntimeError("call reset() before step()")
        return self.pose

    def _observe(self) -> Observation:
        self.last_observation = self.world.render(self._require_reset(), self.camera)
        return self.last_observation

    def _distance_to_goal(self) -> float | None:
        if self.goal is None:
            return None
        pose = self._require_reset()
        return self.goal_field(self.goal).distance(pose.x, pose.y)

    def _info(self, result: MoveResult) -> dict[str, Any]:
        distance = self._distance_to_goal()
        pose = self._require_reset()
        in_region = None if self.goal is None else self.goal_field(self.goal).in_region(pose.x, pose.y)
        return {
            "pose": self.pose,
            "collided": result.collided,
            "distance_travelled": result.distance_travelled,
            "distance_to_goal": distance,
            "in_success_region": in_region,
        }

    def _sample_start(self, field: GeodesicField | None) -> Pose2D:
        grid = self.occupancy
        if field is None:
            return grid.sample_pose(self.np_random, mask=self._largest_component())
        allowed = np.isfinite(field.field) & (field.field >= MIN_START_DISTANCE_M)
        if not allowed.any():
            allowed = np.isfinite(field.field) & ~field.region
        if not allowed.any():
            raise UserError(f"no navigable start can reach the goal in scene {self.scene.name!r}")
        return grid.sample_pose(self.np_random, mask=allowed)

    def _largest_component(self) -> np.ndarray:
        labels = self.occupancy.components
        counts = np.bincount(labels[labels >= 0])
        return labels == int(np.argmax(counts))


def as_polar_action(action) -> PolarAction:
    """A PolarAction, or an array-like (theta, r[, stop])."""
    if isinstance(action, PolarAction):
        return action
    values = np.asarray(action, dtype=float).ravel()
    if len(values) not in (2, 3) or not np.isfinite(values).all():
        raise UserError(f"an action is (theta, r) or (theta, r, stop), got {action!r}")
    return PolarAction(theta=float(values[0]), r=float(values[1]), stop=len(values) == 3 and values[2] > 0.5)


def action_space() -> spaces.Box:
    """(theta, r, stop): heading change in radians, metres forward, a stop when stop > 0.5."""
    return spaces.Box(low=np.array([-math.pi, 0.0, 0.0], np.float32),
                      high=np.array([math.pi, MAX_MOVE_M, 1.0], np.float32))


@functools.lru_cache(maxsize=16)
def _observation_space(height: int, width: int) -> spaces.Dict:
    """One space per image size, shared by every env of that size: a Box keeps full-size low,
    high and bound arrays (4.4 MB at 512x288), which was most of an env's memory when an eval
    built one env per episode in flight."""
    shape = (height, width)
    return spaces.Dict(
        {
            "rgb": spaces.Box(0, 255, (*shape, 3), np.uint8),
            "depth": spaces.Box(0.0, np.inf, shape, np.float32),
            "instance_mask": spaces.Box(-1, np.iinfo(np.int32).max, shape, np.int32),
        }
    )
