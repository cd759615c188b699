"""The registered Gymnasium environments: `vlmnav/ObjectNav-v0` and `vlmnav/GOAT-v0`.

    import gymnasium as gym
    import vlmnav_app.gym_env  # registers the ids (or gym.make("vlmnav_app.gym_env:vlmnav/ObjectNav-v0"))
    env = gym.make("vlmnav/ObjectNav-v0", scene="family_flat")
    obs, info = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

A front end like `episode` and `eval`: the simulator is built by the core's composition root
(core/build.py), goals are the resolver's (scenes/goals.py) and every measure is the core's
(core/measures: success, SPL, path length, steps, collisions), fed the same `StepEvent`s the
stepper gives them. The policy is the caller's, so there is no method and no VLM here.

- observation: {"rgb": (H, W, 3) uint8, "depth": (H, W) float32 metres along the optical axis
  (no hit reads the camera's far plane, 30 m), "pose": (x, y, yaw) float32 in the scene's
  frame, "goal": the goal's text as a VLM would be told it, "goal_image": (H, W, 3) uint8, an
  image goal's picture at the camera's size (black for the other goals)}
- action: (turn, forward, stop) in [-1, 1] x [0, 1] x [0, 1] (Gymnasium's normalised ranges):
  turn by turn * pi radians (+ = left), then move forward * `max_forward_m` metres (default
  VLMnav's longest move, 1.7 m), collision-checked with sliding; stop > 0.5 ends the subtask
  without moving, as the stepper's stop does. Values outside the box are clipped into it.
- reward: the geodesic progress towards the goal's success region in metres, plus
  `SUCCESS_REWARD` on the stop the Success measure credits.
- ObjectNav: one goal (`goal="sofa"` or any text the resolver locates; default: a category of
  the scene drawn per reset); terminated by a stop, truncated by the registry's TimeLimit at
  `defaults.MAX_STEPS["objectnav"]`.
- GOAT: `subtasks` goals in a row (`goals=[...]`: texts the resolver locates, or `Goal`s, image
  goals among them; default: drawn per reset, object and description goals by turns); a subtask ends at a stop or after its budget
  (`defaults.MAX_STEPS["goat"]`), the episode after the last one.
- info: the step's subtask, pose, collision, geodesic distance, whether it is in the success
  region, and "measures": the core's values for that subtask (success, spl, path_length_m...).
"""

from __future__ import annotations

import math
import string
from typing import Any

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .core.build import build_env, resolve_scene
from .core.events import ExecutedAction, Outcome, StepEvent, Usage
from .core.measures import MeasureSet, SubtaskStart
from .core.settings import EpisodeSettings
from .method.settings import ProposerSettings
from .defaults import MAX_STEPS, SUCCESS_DISTANCE_M
from .errors import UserError
from .scenes.goals import MAX_GOAL_TEXT, goal_for_object, goal_instances, located_goal
from .scenes.schema import OBJECTNAV_CATEGORIES, Scene
from .types import Goal, Observation, PolarAction, Pose2D

ENV_IDS = {"objectnav": "vlmnav/ObjectNav-v0", "goat": "vlmnav/GOAT-v0"}
GOAT_SUBTASKS = 5  # the shortest GOAT episode of the bundled set (episodes/goat_v1.json: 5-10)
SUCCESS_REWARD = 1.0
GOAL_CHARSET = string.printable  # what the "goal" Text space holds; other characters become "?"
CHOOSER = "policy"  # the executed action's chooser in the core's StepEvent (a budget step)
EXTENT_MARGIN_M = 1.0  # the pose space: the scene's rooms, this much wider


class NavigationEnv(gym.Env):
    """ObjectNav or GOAT on one scene, for any policy (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        scene: str | Scene = "family_flat",
        task: str = "objectnav",
        goal: str | None = None,
        goals: list[str | Goal] | tuple[str | Goal, ...] | None = None,
        subtasks: int = GOAT_SUBTASKS,
        width: int | None = None,
        height: int | None = None,
        hfov_deg: float | None = None,
        success_distance_m: float = SUCCESS_DISTANCE_M,
        allow_slide: bool = True,
        max_forward_m: float = ProposerSettings().r_max,
        render_mode: str | None = None,
    ):
        if task not in MAX_STEPS:
            raise UserError(f"task: expected one of {', '.join(MAX_STEPS)}, got {task!r}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise UserError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        if not max_forward_m > 0:
            raise UserError(f"max_forward_m: must be positive, got {max_forward_m}")
        self.task, self.render_mode, self.max_steps = task, render_mode, MAX_STEPS[task]
        self.max_forward_m = float(max_forward_m)
        self.scene = scene if isinstance(scene, Scene) else resolve_scene(scene)
        settings = EpisodeSettings(max_steps=self.max_steps, success_distance_m=success_distance_m,
                                   allow_slide=allow_slide, hfov_deg=hfov_deg, width=width, height=height)
        self._fixed = _fixed_goals(self.scene, task, goal, goals)
        self.subtasks = len(self._fixed) if self._fixed else (1 if task == "objectnav" else int(subtasks))
        if self.subtasks < 1:
            raise UserError(f"subtasks: must be at least 1, got {subtasks}")
        self.sim = build_env(self.scene, settings)
        self.observation_space = observation_space(self.sim.camera, scene_extent(self.scene))
        self.action_space = spaces.Box(np.array([-1, 0, 0], np.float32), np.array([1, 1, 1], np.float32))
        self._goals: list[Goal] = []
        self._subtask = 0
        self._measures = MeasureSet()
        self._field: Any = None  # the subtask's GeodesicField
        self._pose: Pose2D | None = None
        self._last: Observation | None = None
        self._reachable: list | None = None

    # -- Gymnasium API ---------------------------------------------------------------------

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """`options={"start": (x, y, yaw)}` starts there (default: a seeded start that can reach
        the first goal, at least 1 m from its success region)."""
        super().reset(seed=seed)
        start = _start_pose((options or {}).get("start"))
        self._goals = self._fixed or self._draw_goals()
        # The simulator's start is drawn from a seed of this env's generator: one seed fixes both.
        observation, info = self.sim.reset(seed=int(self.np_random.integers(2**31)), start=start,
                                           goal=self._goals[0])
        self._pose, self._last = info["pose"], observation
        self._subtask = -1
        self._begin_subtask()
        return self._observation(), self._info(collided=False)

    def step(self, action):
        if self._pose is None:
            raise RuntimeError("call reset() before step()")
        polar = self._polar(action)
        before, collided, travelled = self._pose, False, 0.0
        if not polar.stop:  # a stop does not move: the simulator is not stepped (as the stepper)
            self._last, _, _, _, sim_info = self.sim.step(polar)
            self._pose = sim_info["pose"]
            collided, travelled = bool(sim_info["collided"]), float(sim_info["distance_travelled"])
        event = self._event(polar, before, collided, travelled)
        credited = self._measures.value("success")
        self._measures.update(event)
        reward = _progress(_distance(self._field, before), event.outcome.distance_to_goal_m)
        reward += SUCCESS_REWARD * (self._measures.value("success") - credited)
        info = self._info(collided=collided)
        ended = polar.stop or self._measures.value("steps") >= self.max_steps
        terminated = truncated = False
        if ended and self._subtask + 1 < self.subtasks:
            self._next_subtask()
        elif ended:
            terminated, truncated = polar.stop, not polar.stop
        return self._observation(), float(reward), terminated, truncated, info

    def render(self):
        if self.render_mode == "rgb_array" and self._last is not None:
            return self._last.rgb
        return None

    def close(self) -> None:
        self.sim.close()

    def _polar(self, action) -> PolarAction:
        values = np.asarray(action, dtype=float).ravel()
        if values.shape != (3,) or not np.isfinite(values).all():
            raise UserError(f"an action is three finite numbers (turn, forward, stop), got {action!r}")
        box = self.action_space
        assert isinstance(box, spaces.Box)  # set in __init__
        turn, forward, stop = np.clip(values, box.low, box.high)
        return PolarAction(theta=math.pi * float(turn), r=self.max_forward_m * float(forward), stop=bool(stop > 0.5))

    # -- subtasks and the core's measures ----------------------------------------------------

    @property
    def _here(self) -> Pose2D:
        """Where the body stands (set by reset(): a step or subtask before it is refused)."""
        assert self._pose is not None, "reset() first"
        return self._pose

    def _begin_subtask(self) -> None:
        self._subtask += 1
        goal = self._goals[self._subtask]
        self._field = self.sim.goal_field(goal)
        self._measures = MeasureSet()
        self._measures.reset(SubtaskStart(start=self._here, shortest_path_m=_distance(self._field, self._here),
                                          max_steps=self.max_steps, goal_kind=goal.kind))

    def _next_subtask(self) -> None:
        self.sim.set_goal(self._goals[self._subtask + 1])
        self._begin_subtask()

    def _event(self, polar, before: Pose2D, collided: bool, travelled: float) -> StepEvent:
        """The step as the core's measures read it (no proposal or decision: the policy is the
        caller's)."""
        distance = _distance(self._field, self._here)
        return StepEvent(
            subtask=self._subtask, index=self._measures.value("steps"), goal_kind=self._goals[self._subtask].kind,
            pose_seen=before, proposal=None, decision=None,
            executed=ExecutedAction(polar.theta, polar.r, polar.stop, None, CHOOSER),
            outcome=Outcome(pose_before=before, pose=self._here, collided=collided, distance_travelled_m=travelled,
                            in_region=bool(self._field.in_region(self._here.x, self._here.y)),
                            distance_to_goal_m=distance),
            usage=Usage(), wall_time_s=0.0,
        )

    # -- what the policy sees --------------------------------------------------------------

    def _observation(self) -> dict[str, np.ndarray | str]:
        obs, pose = self._last, self._here
        assert obs is not None  # reset() rendered the first one
        yaw = math.atan2(math.sin(pose.yaw), math.cos(pose.yaw))
        return {  # copies: a stop returns the same frame again, and a caller may keep both
            "rgb": obs.rgb.copy(),
            "depth": np.minimum(obs.depth, self.sim.camera.far).astype(np.float32),
            "pose": np.array([pose.x, pose.y, yaw], np.float32),
            "goal": goal_text(self._goals[self._subtask]),
            "goal_image": goal_image(self._goals[self._subtask], self.sim.camera),
        }

    def _info(self, collided: bool) -> dict[str, Any]:
        pose = self._here
        return {
            "subtask": self._subtask,
            "goal_kind": self._goals[self._subtask].kind,
            "pose": (pose.x, pose.y, pose.yaw),
            "collided": collided,
            "distance_to_goal": _distance(self._field, pose),
            "in_success_region": bool(self._field.in_region(pose.x, pose.y)),
            "measures": self._measures.values(),
        }

    def _draw_goals(self) -> list[Goal]:
        """ObjectNav: one ObjectNav category of the scene; GOAT: distinct objects, object and
        description goals by turns (never two in a row at the same object)."""
        if self.task == "objectnav":
            categories = self._reachable_categories()
            if not categories:
                raise UserError(f"scene {self.scene.name!r} has no object to navigate to")
            return [Goal.of_category(categories[int(self.np_random.integers(len(categories)))])]
        reachable = self._reachable_objects()
        if not reachable:
            raise UserError(f"scene {self.scene.name!r} has no object to navigate to")
        order = [reachable[i] for i in self.np_random.permutation(len(reachable))]
        objects = [order[i % len(order)] for i in range(self.subtasks)]
        return [Goal.of_category(o.category) if i % 2 == 0 else goal_for_object(o) for i, o in enumerate(objects)]

    def _reachable_categories(self) -> list[str]:
        """ObjectNav's categories in the scene with a success region (else any category)."""
        present = sorted({o.category for o in self.scene.objects})
        usable = [c for c in present if c in OBJECTNAV_CATEGORIES] or present
        return [c for c in usable if not self.sim.goal_field(Goal.of_category(c)).empty]

    def _reachable_objects(self) -> list:
        """The scene's objects with a success region (computed once: a geodesic field each)."""
        if self._reachable is None:
            self._reachable = [o for o in self.scene.objects if not self.sim.goal_field(goal_for_object(o)).empty]
        return self._reachable


def observation_space(camera, extent: tuple[float, float, float, float]) -> spaces.Dict:
    """The images of `camera` and a pose within `extent` (x0, y0, x1, y1): finite bounds
    throughout, as Gymnasium's checker asks."""
    shape = (camera.height, camera.width)
    x0, y0, x1, y1 = extent
    return spaces.Dict({
        "rgb": spaces.Box(0, 255, (*shape, 3), np.uint8),
        "depth": spaces.Box(0.0, camera.far, shape, np.float32),
        "pose": spaces.Box(np.array([x0, y0, -math.pi], np.float32), np.array([x1, y1, math.pi], np.float32)),
        "goal": spaces.Text(max_length=MAX_GOAL_TEXT, min_length=0, charset=GOAL_CHARSET),
        "goal_image": spaces.Box(0, 255, (*shape, 3), np.uint8),
    })


def scene_extent(scene: Scene) -> tuple[float, float, float, float]:
    """The rooms' bounding box, `EXTENT_MARGIN_M` wider on every side (walls and all)."""
    x0, y0, x1, y1 = scene.bounds()
    m = EXTENT_MARGIN_M
    return x0 - m, y0 - m, x1 + m, y1 + m


def goal_text(goal: Goal) -> str:
    """What the policy is told, as a VLM is (an image goal's text is usually empty: its picture is
    in "goal_image"; the category of a description or image goal is ground truth, never told), in
    the "goal" space's characters."""
    return "".join(c if c in GOAL_CHARSET else "?" for c in goal.text[:MAX_GOAL_TEXT])


def goal_image(goal: Goal, camera) -> np.ndarray:
    """An image goal's picture at the camera's size; black for the other goals."""
    if goal.kind != "image" or goal.image is None:
        return np.zeros((camera.height, camera.width, 3), np.uint8)
    return cv2.resize(goal.image, (camera.width, camera.height), interpolation=cv2.INTER_AREA)


def _fixed_goals(scene: Scene, task: str, goal: str | None, goals) -> list[Goal]:
    if task == "objectnav":
        if goals is not None:
            raise UserError("ObjectNav takes one goal= text; goals= is GOAT's")
        return [] if goal is None else [located_goal(scene, goal)]
    if goal is not None:
        raise UserError("GOAT takes goals=[...] texts; goal= is ObjectNav's")
    return [_checked(scene, g) if isinstance(g, Goal) else located_goal(scene, g) for g in goals or ()]


def _checked(scene: Scene, goal: Goal) -> Goal:
    """A Goal given as it is (an episode file's, say): it must be located in the scene (the one
    rule, scenes/goals.goal_instances), and an image goal must carry its (H, W, 3) uint8 picture."""
    if not goal_instances(scene, goal):
        raise UserError(f"goals: {goal.label()!r} is not located in scene {scene.name!r}")
    if goal.kind == "image" and not (isinstance(goal.image, np.ndarray) and goal.image.dtype == np.uint8
                                     and goal.image.ndim == 3 and goal.image.shape[2] == 3):
        raise UserError("goals: an image goal needs its picture, an (H, W, 3) uint8 array")
    return goal


def _start_pose(value) -> Pose2D | None:
    if value is None or isinstance(value, Pose2D):
        return value
    values = np.asarray(value, dtype=float).ravel()
    if values.shape != (3,) or not np.isfinite(values).all():
        raise UserError(f"options['start']: expected (x, y, yaw), got {value!r}")
    return Pose2D(*(float(v) for v in values))


def _distance(field, pose: Pose2D) -> float:
    return float(field.distance(pose.x, pose.y))


def _progress(before: float, after: float | None) -> float:
    if after is None or not (math.isfinite(before) and math.isfinite(after)):
        return 0.0
    return before - after


def register_envs() -> None:
    """Register both ids once (the registry's TimeLimit gives the step budget of defaults.py)."""
    for task, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            budget = MAX_STEPS[task] * (GOAT_SUBTASKS if task == "goat" else 1)
            gym.register(id=env_id, entry_point=f"{__name__}:NavigationEnv", kwargs={"task": task},
                         max_episode_steps=budget)


register_envs()

__all__ = ["ENV_IDS", "NavigationEnv", "goal_image", "goal_text", "observation_space", "register_envs"]
