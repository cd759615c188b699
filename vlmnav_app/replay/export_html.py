"""HTML export: one self-contained page that plays an episode with a slider, from `file://`,
with no server and no network: the JPEGs are inlined as data: URLs, the script and style are
inline, and a Content-Security-Policy forbids any fetch (`default-src 'none'`).

Everything from the run (goals, prompts, answers, scene names) is JSON in a
`<script type="application/json">` (every "<" escaped, so no text can close the element) and is
shown with `textContent`, never parsed as HTML.

The 3D view is viser's own static viewer with a scene recording of the episode inlined
(scene_recording.py), in an iframe whose `srcdoc` holds it: it plays on its own timeline, one
second per step, with a "step N" label on the agent (viser's player cannot be driven from the
page's slider). The CSP allows what that viewer needs and nothing from a network: eval and WebAssembly
(its zstd decoder) and blob: workers and images. The viewer draws with WebGL, which Chromium
offers in software (SwiftShader) where there is no GPU; where a browser offers none at all
(switched off, or no renderer), the page removes the frame and says so in words instead of
showing an empty box.

A page is limited in size (export_limits.py): the images' share is checked from their files
before anything is built, the whole page before it is written.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from .export_limits import ExportLimits, check_html, html_image_bytes, progress
from .reader import ReplayEpisode, ReplayRun
from .texts import step_texts, step_title

IMAGE_KINDS = ("annotated", "map", "raw")


def _data_url(path: Path | None) -> str:
    if path is None:
        return ""
    return "data:image/jpeg;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def episode_payload(run: ReplayRun, episode: ReplayEpisode, show_progress: bool = False) -> dict[str, Any]:
    steps = []
    for position, step in progress(enumerate(episode.steps), len(episode.steps), f"html {episode.id}",
                                   show_progress, unit="step"):
        texts = step_texts(step, episode.chooser)
        steps.append({
            "title": step_title(episode, position), "chosen": texts.chosen, "outcome": texts.outcome,
            "usage": texts.usage, "parsed": texts.parsed, "prompt": texts.prompt, "answer": texts.answer,
            "images": {kind: _data_url(step.images.get(kind)) for kind in IMAGE_KINDS},
        })
    return {
        "run": f"{run.kind} run {run.path.name}", "episode": episode.id, "scene": episode.scene,
        "method": episode.method, "backend": episode.backend, "goals": episode.goals,
        "result": episode.outcome_text(), "steps": steps,
    }


def _script_json(data: dict[str, Any]) -> str:
    """JSON that is safe inside <script>: no "<" (so no "</script>"), no line separators."""
    text = json.dumps(data, ensure_ascii=True, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def export_html(run: ReplayRun, episode: ReplayEpisode, out: Path, with_3d: bool = True,
                limits: ExportLimits = ExportLimits(), show_progress: bool = False) -> int:
    """Write the page; returns its number of steps."""
    from .scene_recording import scene_recording_html

    check_html(episode, html_image_bytes(episode, IMAGE_KINDS), limits)
    payload = episode_payload(run, episode, show_progress)
    title = html.escape(f"VLMnav replay: {episode.id} ({episode.scene})")
    viewer, note = scene_recording_html(run, episode) if with_3d else (None, "left out")
    if viewer is not None:
        frame = (f'<iframe id="scene3d" title="3D view" srcdoc="{html.escape(viewer, quote=True)}"></iframe>'
                 f'<p class="note">{html.escape(note)}</p>' if note else
                 f'<iframe id="scene3d" title="3D view" srcdoc="{html.escape(viewer, quote=True)}"></iframe>')
    else:
        frame = f'<p class="note">3D view: {html.escape(note)}</p>'
    page = PAGE.replace("__TITLE__", title).replace("__SCENE3D__", frame + NEEDS_WEBGL)
    data = page.replace("__DATA__", _script_json(payload)).encode("utf-8")
    check_html(episode, len(data), limits)
    out.write_bytes(data)
    return len(payload["steps"])


NEEDS_WEBGL = ('<p id="needs-webgl" class="note" hidden>The 3D view needs WebGL, which this browser does not '
               'offer (switched off, or neither a GPU nor a software renderer): the images, the map and the '
               'texts above are the whole replay.</p>')

PAGE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy"
 content="default-src 'none'; img-src data: blob:; style-src 'unsafe-inline'; font-src data:; script-src 'unsafe-inline' 'unsafe-eval' 'wasm-unsafe-eval' blob:; worker-src blob:; connect-src data: blob:; frame-src 'self' about:">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>__TITLE__</title>
<style>
body{font:14px/1.4 system-ui,sans-serif;margin:0;background:#f4f4f6;color:#222}
header{padding:10px 16px;background:#1d2330;color:#fff}
header h1{font-size:17px;margin:0 0 4px}
main{display:grid;grid-template-columns:minmax(0,3fr) minmax(0,2fr);gap:12px;padding:12px 16px}
figure{margin:0 0 8px}figure img{width:100%;background:#ccc;display:block}
figcaption{font-size:12px;color:#555}
.controls{display:flex;gap:8px;align-items:center;padding:8px 16px;background:#fff;border-bottom:1px solid #ddd;flex-wrap:wrap}
.controls input[type=range]{flex:1;min-width:200px}
pre{white-space:pre-wrap;word-break:break-word;background:#fff;border:1px solid #ddd;padding:8px;max-height:320px;overflow:auto;font-size:12px}
.facts div{margin:2px 0}#result{font-weight:bold}
#scene3d{width:100%;height:460px;border:1px solid #ddd;background:#fff}.note{font-size:12px;color:#555}
</style></head><body>
<header><h1 id="heading"></h1><div id="meta"></div></header>
<div class="controls">
<button id="prev" title="Previous step (left arrow)">&#9664;</button>
<button id="play">Play</button>
<button id="next" title="Next step (right arrow)">&#9654;</button>
<label>Speed <select id="speed"><option value="0.5">0.5 steps/s</option><option value="1" selected>1 step/s</option>
<option value="2">2 steps/s</option><option value="5">5 steps/s</option></select></label>
<input id="slider" type="range" min="0" value="0" step="1" aria-label="Step">
<span id="position"></span>
</div>
<main><section>
<figure><img id="annotated" alt="annotated view"><figcaption>What the VLM saw (annotated; the executed arrow highlighted)</figcaption></figure>
<figure><img id="raw" alt="camera image"><figcaption>Camera image</figcaption></figure>
</section><section>
<figure><img id="map" alt="explored map"><figcaption>Explored map (top-down)</figcaption></figure>
<div class="facts"><div id="title"></div><div>Chosen: <b id="chosen"></b></div><div>Parsed: <span id="parsed"></span></div>
<div>Outcome: <span id="outcome"></span></div><div id="usage"></div><div id="result"></div></div>
<h3>Prompt</h3><pre id="prompt"></pre><h3>Raw answer</h3><pre id="answer"></pre>
</section></main>
<section style="padding:0 16px 16px"><h3>3D view (viser's player: its own timeline, one second per step, the agent labelled "step N")</h3>
__SCENE3D__</section>
<script type="application/json" id="replay-data">__DATA__</script>
<script>
(function(){
const data = JSON.parse(document.getElementById("replay-data").textContent);
const $ = (id) => document.getElementById(id);
const steps = data.steps, slider = $("slider"), play = $("play");
let position = 0, timer = null;
$("heading").textContent = "Replay: " + data.episode + " in " + data.scene;
$("meta").textContent = data.run + " \\u00b7 method " + data.method + " \\u00b7 backend " + data.backend +
  " \\u00b7 goal(s): " + data.goals.join(", ") + " \\u00b7 no model is asked: this page only shows what was stored";
slider.max = String(Math.max(0, steps.length - 1));
function show(index){
  position = Math.max(0, Math.min(steps.length - 1, index));
  const step = steps[position];
  for (const kind of ["annotated", "raw", "map"]) { $(kind).src = step.images[kind] || ""; }
  for (const key of ["title", "chosen", "parsed", "outcome", "usage", "prompt", "answer"]) { $(key).textContent = step[key]; }
  slider.value = String(position);
  $("position").textContent = (position + 1) + " / " + steps.length;
  const last = position === steps.length - 1;
  $("result").textContent = last ? "Result: " + data.result : "";
  document.body.dataset.step = String(position);
  if (last) { document.body.dataset.ended = "1"; }
}
function stop(){ if (timer !== null) { clearInterval(timer); timer = null; } play.textContent = "Play"; }
function start(){
  stop();
  if (position >= steps.length - 1) { show(0); }
  play.textContent = "Pause";
  timer = setInterval(() => { if (position >= steps.length - 1) { stop(); } else { show(position + 1); } },
                      1000 / Number($("speed").value));
}
play.addEventListener("click", () => { if (timer === null) { start(); } else { stop(); } });
$("speed").addEventListener("change", () => { if (timer !== null) { start(); } });
$("prev").addEventListener("click", () => { stop(); show(position - 1); });
$("next").addEventListener("click", () => { stop(); show(position + 1); });
slider.addEventListener("input", () => { stop(); show(Number(slider.value)); });
document.addEventListener("keydown", (e) => {
  if (e.target === slider) { return; }  // the slider moves itself on arrow keys
  if (e.key === "ArrowLeft") { stop(); show(position - 1); } else if (e.key === "ArrowRight") { stop(); show(position + 1); }
});
if (steps.length) { show(0); } else { $("title").textContent = "This episode has no steps."; }
// The 3D viewer needs WebGL (a software one will do): without it, words instead of an empty frame.
const webgl = (() => { try { const c = document.createElement("canvas");
  return !!(c.getContext("webgl2") || c.getContext("webgl")); } catch (e) { return false; } })();
document.body.dataset.webgl = webgl ? "1" : "0";
if (!webgl && $("scene3d")) { $("scene3d").remove(); $("needs-webgl").hidden = false; }
})();
</script></body></html>
"""
