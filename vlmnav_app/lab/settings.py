"""What the What-if controls change, as one typed value, and how it maps onto the core's
settings (`EpisodeSettings`, and through `core.build` onto the camera and `MethodSettings`).

Defaults come from where the settings live (CameraConfig, MethodSettings): `WhatIf.defaults()`
is the "paper defaults" reset; `WhatIf.from_episode(settings)` is what a console started with.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from vlmnav_app.core.build import camera_config, method_settings
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.method.settings import MethodSettings
from vlmnav_app.sim.camera import CameraConfig

# Arrow colours a teacher can pick (RGB): the paper's red first.
ARROW_COLOURS: dict[str, tuple[int, int, int]] = {
    "red (paper)": (255, 0, 0),
    "blue": (0, 90, 255),
    "yellow": (255, 210, 0),
    "magenta": (230, 0, 230),
}
# Resolutions offered (16:9 as the paper's 1920x1080; the first is the console's default).
RESOLUTIONS: tuple[tuple[int, int], ...] = ((512, 288), (320, 180), (640, 360), (960, 540), (1280, 720))
# Label positions: where the numbered circle sits along its arrow.
LABEL_POSITIONS: dict[str, float] = {"at the end (paper)": 1.0, "three quarters": 0.75, "half way": 0.5}


@dataclass(frozen=True)
class WhatIf:
    hfov_deg: float
    width: int
    height: int
    r_max: float
    theta_delta_deg: float
    clip_fraction: float
    navigability: str
    history: int
    arrow_scale: float  # line width, circle and number size, times the paper's
    arrow_colour: str  # a key of ARROW_COLOURS
    label_position: str  # a key of LABEL_POSITIONS

    @staticmethod
    def defaults() -> "WhatIf":
        camera, method = CameraConfig(), MethodSettings()
        return WhatIf(
            hfov_deg=camera.hfov_deg, width=camera.width, height=camera.height,
            r_max=method.proposer.r_max, theta_delta_deg=method.proposer.theta_delta_deg,
            clip_fraction=method.proposer.clip_fraction, navigability=method.navigability.mode,
            history=method.history.frames, arrow_scale=1.0,
            arrow_colour=_colour_name(method.projection.line_color),
            label_position=_label_name(method.projection.label_fraction),
        )

    @staticmethod
    def from_episode(settings: EpisodeSettings) -> "WhatIf":
        """The controls as an episode's settings set them (unset fields: the defaults)."""
        camera, method = camera_config(settings), method_settings(settings, seed=0)
        projection = method.projection
        base = ProjectionDefaults.line_width
        return WhatIf(
            hfov_deg=camera.hfov_deg, width=camera.width, height=camera.height,
            r_max=method.proposer.r_max, theta_delta_deg=method.proposer.theta_delta_deg,
            clip_fraction=method.proposer.clip_fraction, navigability=method.navigability.mode,
            history=method.history.frames, arrow_scale=round(projection.line_width / base, 3),
            arrow_colour=_colour_name(projection.line_color),
            label_position=_label_name(projection.label_fraction),
        )

    def with_(self, **changes: Any) -> "WhatIf":
        return replace(self, **changes)

    def episode_settings(self, base: EpisodeSettings) -> EpisodeSettings:
        """`base` with these values: the camera and navigability/history through their own
        fields, the rest as method overrides; a value equal to its default is left unset, so
        the settings (and the CLI flags printed from them) name only what differs."""
        defaults = WhatIf.defaults()
        overrides = {section: dict(values) for section, values in base.method_overrides.items()}
        proposer = overrides.setdefault("proposer", {})
        projection = overrides.setdefault("projection", {})
        for name in ("r_max", "theta_delta_deg", "clip_fraction"):
            _set_or_clear(proposer, name, getattr(self, name), getattr(defaults, name))
        paper = ProjectionDefaults
        for name in ("line_width", "outline_width", "text_scale", "text_thickness", "circle_padding", "turn_text_scale"):
            default = getattr(paper, name)
            _set_or_clear(projection, name, round(default * self.arrow_scale, 3), default)
        _set_or_clear(projection, "line_color", ARROW_COLOURS[self.arrow_colour], paper.line_color)
        _set_or_clear(projection, "label_fraction", LABEL_POSITIONS[self.label_position], paper.label_fraction)
        overrides = {section: values for section, values in overrides.items() if values}
        camera = CameraConfig()
        return base.with_(
            hfov_deg=None if self.hfov_deg == camera.hfov_deg else float(self.hfov_deg),
            width=None if self.width == camera.width else int(self.width),
            height=None if self.height == camera.height else int(self.height),
            navigability=None if self.navigability == defaults.navigability else self.navigability,
            history=None if self.history == defaults.history else int(self.history),
            method_overrides=overrides,
        )


ProjectionDefaults = MethodSettings().projection


def _set_or_clear(section: dict, name: str, value, default) -> None:
    if value == default:
        section.pop(name, None)
    else:
        section[name] = value


def _colour_name(rgb) -> str:
    return next((name for name, value in ARROW_COLOURS.items() if tuple(value) == tuple(rgb)), next(iter(ARROW_COLOURS)))


def _label_name(fraction: float) -> str:
    return next((name for name, value in LABEL_POSITIONS.items() if value == fraction), next(iter(LABEL_POSITIONS)))
