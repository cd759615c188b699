"""`NavEnv`: the simulator as a Gymnasium environment.

    env = NavEnv(scene, camera=CameraConfig(), allow_slide=True, success_distance=1.0)
    obs, info = env.reset(seed=0, goal=Goal(kind="object", category="sofa"))
    obs, reward, terminated, truncated, info = env.step(PolarAction(theta, r))

Observations are `vlmnav_app.types.Observation` objects (their arrays are what
`observation_space` describes). Actions are `PolarAction`s, or array-likes (theta, r[, stop])
as `action_space` describes. `reward` is the geodesic progress towards the goal in metres
(0 without a goal). An episode terminates when the agent stops; it is truncated after
`max_steps` steps, if set. The success rule: the agent called stop while inside the goal's
success region (see regions.py). Same scene, seed and actions give the same poses and images.
"""

from __future__ import annotations

import functools
import math
from dataclasses import astuple
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from vlmnav_app.defaults import SUCCESS_DISTANCE_M
from vlmnav_app.errors import UserError
from vlmnav_app.scenes.parts import scene_parts
from vlmnav_app.scenes.schema import Scene
from vlmnav_app.types import Goal, Observation, PolarAction, Pose2D

from .camera import CameraConfig
from .motion import AgentBody, AgentConfig, MoveResult
from .occupancy import DEFAULT_CELL_M, GeodesicField, OccupancyGrid
from .regions import RegionConfig, SuccessRegions
from .scene_maps import MapKey, SceneMaps
from .world import PybulletWorld

MAX_START_TRIES = 500
MIN_START_DISTANCE_M = 1.0  # sampled starts are at least this far (geodesic) from the goal


class NavEnv(gym.Env):
    """One scene, one agent, one camera."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scene: Scene,
        camera: CameraConfig | None = None,
        allow_slide: bool = True,
        success_distance: float = SUCCESS_DISTANCE_M,
        agent: AgentConfig | None = None,
        max_steps: int | None = None,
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
        if max_steps is not None and max_steps < 1:
            raise UserError(f"max_steps must be at least 1, got {max_steps}")
        self.scene = scene
        self.camera = camera or CameraConfig()
        self.allow_slide = allow_slide
        self.success_distance = float(success_distance)
        self.agent = agent or AgentConfig()
        self.max_steps = max_steps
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
        self.action_space = spaces.Box(
            low=np.array([-math.pi, 0.0], np.float32), high=np.array([math.pi, 10.0], np.float32)
        )
        self.pose: Pose2D | None = None
        self.goal: Goal | None = None
        self.last_observation: Observation | None = None
        self._path_length = 0.0
        self._steps = 0
        self._stopped = False

    # ------------------------------------------------------------ cached maps
    @property
    def occupancy(self) -> OccupancyGrid:
        """Navigable cells for the agent's cylinder (obstacles inflated by its radius)."""
        if self._occupancy is None:
            self._occupancy = self.maps.occupancy(
                self._map_key,
                lambda clearance=None: OccupancyGrid(self.parts, self.agent, cell_m=self._cell_m, clearance=clearance),
            )
        return self._occupancy

    @property
    def regions(self) -> SuccessRegions:
        if self._regions is None:
            config = RegionConfig(success_distance_m=self.success_distance, eye_height_m=self.camera.height_m)
            self._regions = SuccessRegions(self.world, self.occupancy, config)
            self._regions._cache = self.maps.region_cache(self._map_key)  # masks shared per scene
        return self._regions

    def goal_instances(self, goal: Goal) -> list[str]:
        """The object instances that satisfy a goal: every instance of the category for an
        object goal, the one named instance for description and image goals."""
        if goal.kind == "object":
            category = goal.category or goal.text
            instances = self.regions.instance_ids(category)
            if not instances:
                raise UserError(f"scene {self.scene.name!r} has no {category!r} to navigate to")
            return instances
        if not goal.instance_id:
            raise UserError(f"a {goal.kind} goal needs the instance_id of its object")
        if goal.instance_id not in self.regions.instance_ids():
            raise UserError(f"scene {self.scene.name!r} has no object {goal.instance_id!r}")
        return [goal.instance_id]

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
        super().reset(seed=seed)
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
        self._path_length, self._steps, self._stopped = 0.0, 0, False
        obs = self._observe()
        return obs, self._info(MoveResult(start, False, 0.0))

    def set_goal(self, goal: Goal | None) -> dict[str, Any]:
        """Switch to a new goal without moving (GOAT's subtasks); clears the stop."""
        self._require_reset()
        self.goal = goal
        if goal is not None:
            self.goal_field(goal)
        self._stopped = False
        self._steps = 0
        self._path_length = 0.0
        return self._info(MoveResult(self.pose, False, 0.0))

    def step(self, action) -> tuple[Observation, float, bool, bool, dict[str, Any]]:
        self._require_reset()
        action = as_polar_action(action)
        if not (math.isfinite(action.theta) and math.isfinite(action.r) and action.r >= 0):
            raise UserError(f"an action needs a finite theta and r >= 0, got theta={action.theta} r={action.r}")
        before = self._distance_to_goal()
        if action.stop:
            result = MoveResult(self.pose, False, 0.0)
            self._stopped = True
        else:
            result = self.body.move(self.pose, action.theta, action.r, allow_slide=self.allow_slide)
            self.pose = result.pose
            self._path_length += result.distance_travelled
        self._steps += 1
        obs = self._observe()
        after = self._distance_to_goal()
        reward = 0.0
        if before is not None and after is not None and math.isfinite(before) and math.isfinite(after):
            reward = before - after
        truncated = self.max_steps is not None and self._steps >= self.max_steps and not self._stopped
        return obs, float(reward), self._stopped, bool(truncated), self._info(result)

    def dry_run_move(self, pose: Pose2D, theta: float, r: float) -> MoveResult:
        """Where the collision-checked move (this episode's sliding setting) from `pose` would
        end, changing nothing: no pose, path length, step count or render; the pybullet world is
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
    def _require_reset(self) -> None:
        if self.pose is None:
            raise RuntimeError("call reset() before step()")

    def _observe(self) -> Observation:
        self.last_observation = self.world.render(self.pose, self.camera)
        return self.last_observation

    def _distance_to_goal(self) -> float | None:
        if self.goal is None:
            return None
        return self.goal_field(self.goal).distance(self.pose.x, self.pose.y)

    def _info(self, result: MoveResult) -> dict[str, Any]:
        distance = self._distance_to_goal()
        in_region = None if self.goal is None else self.goal_field(self.goal).in_region(self.pose.x, self.pose.y)
        return {
            "pose": self.pose,
            "collided": result.collided,
            "distance_travelled": result.distance_travelled,
            "path_length": self._path_length,
            "distance_to_goal": distance,
            "in_success_region": in_region,
            "stopped": self._stopped,
            "success": bool(self._stopped and in_region),
            "steps": self._steps,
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
