"""The What if tab: the method's settings changed live on the current pose (no step). A dropdown
re-proposes at once; a slider once its value has stopped changing for `TYPING_QUIET_S` (its box
sends every keystroke: typing "80" must not apply "8" first); "Paper defaults" puts every control
back to the settings' defaults; the command line that reproduces the settings is shown to copy.
After each re-proposal the controls are set to the values it used, so the box, the slider, the
image and the flags always agree."""

from __future__ import annotations

import threading
from dataclasses import fields

import numpy as np
import viser

from vlmnav_app.lab.history import MAX_FRAMES
from vlmnav_app.lab.settings import ARROW_COLOURS, LABEL_POSITIONS, RESOLUTIONS, WhatIf
from vlmnav_app.lab.whatif import WhatIfResult, what_if
from vlmnav_app.plugins import NAVIGABILITY_MODES
from vlmnav_app.web.images import fit_width, placeholder
from vlmnav_app.web.safe_text import add_markdown, code_block, join, markdown
from vlmnav_app.web.widgets import wrap_lines

ANNOTATED_LABEL = "What if: what the VLM would see"
# A slider's typed value applies this long after its last keystroke (a drag settles the same way).
TYPING_QUIET_S = 0.6
# Sliders whose range does not start at 0 would refuse the first keystrokes of a typed value
# ("8" of "80" is below 60): their track starts at 0 and the value is raised to the real minimum
# when it applies, with a note. The real ranges:
TYPED_RANGES = {"hfov_deg": (60, 150), "r_max": (0.8, 3.0), "clip_fraction": (0.3, 1.0), "arrow_scale": (0.5, 2.5)}
MAP_LABEL = "What if: explored map"


def resolution_label(width: int, height: int) -> str:
    return f"{width}x{height}"


class WhatIfTab:
    def __init__(self, gui, lab, width: int, jpeg_quality: int):
        self.lab, self.width = lab, width
        self._suppress = False  # while Paper defaults sets the controls
        self._pending = False  # a re-propose job is queued: it reads the controls when it runs
        self._timer: threading.Timer | None = None  # a slider's value settling (TYPING_QUIET_S)
        self._timer_lock = threading.Lock()
        self.shown_step, self.shown_observation = None, None
        self.applied: WhatIf | None = None  # what the shown image was proposed with
        self.raised: list[str] = []  # typed values below a minimum, raised to it (said under the image)
        self.result: WhatIfResult | None = None
        start = WhatIf.from_episode(lab.app.session.episode_settings)
        self.header = add_markdown(gui, markdown(
            "Change a setting: the method proposes again **on the same pose** (nothing moves)."))
        self.reset = gui.add_button("Paper defaults")
        resolutions = [resolution_label(*r) for r in RESOLUTIONS]
        if resolution_label(start.width, start.height) not in resolutions:
            resolutions.insert(0, resolution_label(start.width, start.height))
        self.controls = {
            "hfov_deg": gui.add_slider("Horizontal FOV (deg)", min=0, max=150, step=1, initial_value=start.hfov_deg,
                                       marks=((60, "60"), (90, "90"), (131, "131"), (150, "150"))),
            "resolution": gui.add_dropdown("Image resolution", tuple(resolutions),
                                           initial_value=resolution_label(start.width, start.height)),
            "r_max": gui.add_slider("r_max: longest arrow (m)", min=0.0, max=3.0, step=0.05, initial_value=start.r_max,
                                    marks=((0.8, "0.8"), (3.0, "3"))),
            "theta_delta_deg": gui.add_slider("theta_delta: ray spacing (deg)", min=5.0, max=60.0, step=0.1,
                                              initial_value=start.theta_delta_deg),
            "clip_fraction": gui.add_slider("Clip fraction of free distance", min=0.0, max=1.0, step=0.01,
                                            initial_value=round(start.clip_fraction, 2),
                                            marks=((0.3, "0.3"), (1.0, "1"))),
            "navigability": gui.add_dropdown("Navigability mode", NAVIGABILITY_MODES.names(), initial_value=start.navigability),
            "history": gui.add_slider("History K (past frames in the prompt)", min=0, max=MAX_FRAMES, step=1,
                                      initial_value=start.history),
            "arrow_scale": gui.add_slider("Arrow size (x paper)", min=0.0, max=2.5, step=0.25, initial_value=start.arrow_scale,
                                          marks=((0.5, "0.5"), (2.5, "2.5"))),
            "arrow_colour": gui.add_dropdown("Arrow colour", tuple(ARROW_COLOURS), initial_value=start.arrow_colour),
            "label_position": gui.add_dropdown("Number position on the arrow", tuple(LABEL_POSITIONS),
                                               initial_value=start.label_position),
        }
        blank = placeholder(width, width * 9 // 16, "what if...")
        self.annotated = gui.add_image(blank, label=ANNOTATED_LABEL, format="jpeg", jpeg_quality=jpeg_quality)
        self.map = gui.add_image(placeholder(width, width, "map"), label=MAP_LABEL, format="jpeg", jpeg_quality=jpeg_quality)
        self.facts = add_markdown(gui)
        self.command = add_markdown(gui)
        with gui.add_folder("What if: prompt", expand_by_default=False):
            self.prompt = add_markdown(gui)
        for control in self.controls.values():
            typed = isinstance(control, viser.GuiSliderHandle)
            control.on_update(lambda e, typed=typed: self._changed(e.client, typed=typed))
        self.reset.on_click(lambda e: self.paper_defaults(e.client))

    # -- the controls ----------------------------------------------------------------------

    def whatif(self) -> WhatIf:
        """The controls' values (each already checked by gui_guard against what it offers),
        a typed value below its slider's real minimum raised to it (`self.raised` says which)."""
        values = {name: control.value for name, control in self.controls.items() if name != "resolution"}
        self.raised = []
        for name, (low, _) in TYPED_RANGES.items():
            if values[name] < low:
                self.raised.append(f"{self.controls[name].label} {values[name]:g} is below {low:g}: {low:g} is used")
                values[name] = low
        width, height = (int(v) for v in self.controls["resolution"].value.split("x"))
        values.update(width=width, height=height, history=int(values["history"]))
        # The slider holds 0.67 for the default 2/3: that position means the exact default.
        default_clip = WhatIf.defaults().clip_fraction
        if values["clip_fraction"] == round(default_clip, 2):
            values["clip_fraction"] = default_clip
        return WhatIf(**{f.name: values[f.name] for f in fields(WhatIf)})

    def set_controls(self, whatif: WhatIf) -> None:
        self._suppress = True
        try:
            for name, control in self.controls.items():
                control.value = resolution_label(whatif.width, whatif.height) if name == "resolution" \
                    else (round(whatif.clip_fraction, 2) if name == "clip_fraction" else getattr(whatif, name))
        finally:
            self._suppress = False

    def paper_defaults(self, client=None):
        self.set_controls(WhatIf.defaults())
        return self._changed(client, exact=WhatIf.defaults())

    def _changed(self, client=None, exact: WhatIf | None = None, typed: bool = False):
        """Re-propose with the controls as they are when the job runs (a burst of slider
        updates makes one job, not one each). `typed`: a slider's box or track; the job waits
        until its value has settled for TYPING_QUIET_S."""
        if self._suppress:
            return None
        if typed:
            with self._timer_lock:
                if self._timer is not None:
                    self._timer.cancel()
                self._timer = threading.Timer(TYPING_QUIET_S, self._changed, args=(client,))
                self._timer.daemon = True
                self._timer.start()
            return None
        if self._pending and exact is None:
            return None
        self._pending = True

        def job() -> None:
            self._pending = False
            context = self.lab.context()
            if exact is None and self.whatif() == self.applied and context.observation is self.shown_observation:
                self.set_controls(self.applied)  # a refused keystroke's box shows what is used
                return
            self.show(context, exact)

        return self.lab.run(job, client)

    # -- drawing ---------------------------------------------------------------------------

    def show(self, context, whatif: WhatIf | None = None) -> None:
        raised = []
        if whatif is None:
            whatif, raised = self.whatif(), self.raised
        self.result = result = what_if(context, whatif, history=self.lab.history.entries)
        self.applied = whatif
        self.set_controls(whatif)  # every tab's box and slider show what the image was made with
        self.shown_step, self.shown_observation = context.step, context.observation
        proposal = result.proposal
        self.annotated.image = fit_width(result.image, self.width)
        if not np.array_equal(self.map.image, result.map_image):  # an arrow style leaves the map as it was
            self.map.image = fit_width(result.map_image, self.width)
        moves = [c for c in proposal.candidates if c.kind == "move"]
        rendered = "re-rendered from the same pose" if result.observation is not context.observation else "the episode's own view"
        self.facts.content = markdown(
            "Step **{step}** · {rendered} ({w}x{h}) · **{n}** moves offered{turn} · history frames sent: {k}",
            step=context.step, rendered=rendered, w=result.observation.intrinsics.width,
            h=result.observation.intrinsics.height, n=len(moves),
            turn=" + turn-around" if any(c.kind == "turn_around" for c in proposal.candidates) else "",
            k=len(proposal.action_images) - 1)
        if raised:
            self.facts.content = join([self.facts.content, markdown("  \n{raised}", raised="; ".join(raised))], "")
        self.command.content = join([markdown("Reproduce these settings:"), code_block(result.command)])
        self.prompt.content = code_block(wrap_lines(proposal.action_prompt))
        self.episode_moved(context.step, context.observation)

    def episode_moved(self, step: int, observation=None) -> None:
        if self.result is not None and observation is not None and observation is not self.shown_observation:
            self.header.content = markdown(
                "Showing step {shown}; **the episode has moved on (step {now})**: change a setting or press "
                "Paper defaults to propose on the current view.", shown=self.shown_step, now=step)
        else:
            self.header.content = markdown(
                "Change a setting: the method proposes again **on the same pose** (nothing moves).")
