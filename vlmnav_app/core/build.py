"""The composition root: scene, environment, backend and agent from `EpisodeSettings`.

Every front end builds its episode here (`episode`, `eval` workers, the console's Load), so
a setting means the same everywhere. Building anything that can fail on bad input (an unknown
scene, a missing API key, a bad camera) raises UserError before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserError
from .settings import EpisodeSettings


def resolve_scene(name: str | Path, base_dir: Path | None = None):
    """A bundled scene by name (`vlmnav-app scenes list`), or a scene file; a relative file path
    is read from `base_dir` when one is given (an episode file's folder)."""
    from ..scenes import catalog

    text = str(name)
    if catalog.is_scene_file(text) and base_dir is not None and not Path(text).is_absolute():
        return catalog.load_named(base_dir / text)
    return catalog.load_named(name)


def camera_config(settings: EpisodeSettings):
    from ..sim.camera import CameraConfig

    changes: dict[str, Any] = {"width": settings.width, "height": settings.height, "hfov_deg": settings.hfov_deg}
    return CameraConfig(**{key: value for key, value in changes.items() if value is not None})


def build_env(scene, settings: EpisodeSettings, maps=None, world=None):
    """`maps`: the scene's shared `SceneMaps` (default: the process's for this scene's content);
    `world`: a pybullet world of this scene to share (default: the env builds its own)."""
    from ..sim.env import NavEnv

    return NavEnv(
        scene,
        camera=camera_config(settings),
        allow_slide=settings.allow_slide,
        success_distance=settings.success_distance_m,
        maps=maps,
        world=world,
    )


def method_settings(settings: EpisodeSettings, seed: int):
    """MethodSettings with the episode's overrides; depth noise and PIVOT's sampling are seeded
    by the episode's seed (unless an override names a seed)."""
    from ..method.settings import MethodSettings

    overrides: dict[str, dict[str, Any]] = {}
    for section, values in settings.method_overrides.items():
        if not isinstance(values, dict):
            raise UserError(f"method_overrides.{section}: expected a table of settings")
        overrides[section] = dict(values)
    navigability = overrides.setdefault("navigability", {})
    if settings.navigability is not None:
        navigability["mode"] = settings.navigability
    if settings.depth_noise is not None:
        navigability["depth_noise_std"] = settings.depth_noise
    navigability.setdefault("depth_noise_seed", seed)
    if not settings.allow_slide:  # the stuck fallback's ray moves only help a body that slides
        navigability.setdefault("stuck_fallback", None)
    if settings.history is not None:
        overrides.setdefault("history", {})["frames"] = settings.history
    overrides.setdefault("pivot", {}).setdefault("seed", seed)
    try:
        return MethodSettings().with_overrides(**overrides)
    except AttributeError:  # a section MethodSettings does not have (a typo in --set or a sweep file)
        unknown = sorted(set(overrides) - set(MethodSettings().to_dict()))
        raise UserError(f"method settings: unknown section(s) {', '.join(unknown)}") from None
    except (TypeError, ValueError) as error:
        raise UserError(f"method settings: {str(error).splitlines()[0]}") from None


def backend_name(settings: EpisodeSettings) -> str:
    from ..vlm.registry import default_backend_name

    return settings.vlm or default_backend_name()


def build_backend(settings: EpisodeSettings, seed: int):
    from ..vlm.limiter import CallLimits
    from ..vlm.registry import make_backend
    from ..vlm.retry import RetryPolicy

    retry = RetryPolicy(max_attempts=settings.vlm_retries + 1) if settings.vlm_retries is not None else None
    return make_backend(
        backend_name(settings),
        model=settings.model or None,
        base_url=settings.base_url or None,
        timeout_s=settings.vlm_timeout_s,
        retry=retry,
        seed=seed,
        stop_probability=settings.random_stop_probability,
        limits=CallLimits(settings.vlm_max_concurrent, settings.vlm_requests_per_minute),
    )


def build_agent(settings: EpisodeSettings, backend, seed: int):
    from ..method import make_agent

    return make_agent(settings.method, method_settings(settings, seed), backend)


def build_stepper(settings: EpisodeSettings, env, backend, agent):
    from .stepper import EpisodeStepper

    return EpisodeStepper(env, agent, backend, max_steps=settings.max_steps)


@dataclass
class EpisodeParts:
    """Everything one episode runs on; `stepper` steps it."""

    settings: EpisodeSettings
    scene: Any
    env: Any
    backend: Any
    agent: Any
    stepper: Any

    def close(self) -> None:
        self.env.close()


def build_episode(settings: EpisodeSettings, scene, seed: int = 0) -> EpisodeParts:
    """All parts for `scene` (a Scene, a bundled name or a scene file). The backend is built
    first: a missing key fails before pybullet starts."""
    backend = build_backend(settings, seed)
    if not hasattr(scene, "objects"):
        scene = resolve_scene(scene)
    env = build_env(scene, settings)
    try:
        agent = build_agent(settings, backend, seed)
    except Exception:
        env.close()
        raise
    return EpisodeParts(settings, scene, env, backend, agent, build_stepper(settings, env, backend, agent))


def backend_label(backend: Any) -> str:
    """How a backend is named to people: its label, else "name (model)"."""
    label = getattr(backend, "label", "")
    if label:
        return label
    model = getattr(backend, "model", "")
    return f"{backend.name} ({model})" if model else backend.name
