"""Videos that stream and show the whole path: the MP4's index before its media data, the GIF's
map panel holding every recorded pose, the HTML page's 3D view drawn with software WebGL or
replaced by words where there is no WebGL, and the size limits' one-line refusals."""

from __future__ import annotations

import io
import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.testing.browser import CHROMIUM_ARGS, chromium_path
from vlmnav_app.core.build import build_episode, resolve_scene
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.errors import UserError
from vlmnav_app.replay.cli import export_episode
from vlmnav_app.replay.export_gif import export_gif
from vlmnav_app.replay.export_html import export_html
from vlmnav_app.replay.export_limits import ExportLimits
from vlmnav_app.replay.map_panel import panel_geometry, path_pixels, path_points
from vlmnav_app.replay.reader import open_run
from vlmnav_app.runner.episode import run_episode
from vlmnav_app.scenes.goals import located_goal

from tests.conftest import run_cli

FRAME_HEIGHT = 288  # FrameSettings.height


@pytest.fixture(scope="module")
def long_run(tmp_path_factory) -> Path:
    """The oracle's 8 steps to the oven in family_flat: a path over 6 m from its last pose, longer
    than the stored map's 8 m window around the agent can show."""
    out = tmp_path_factory.mktemp("long") / "episode"
    scene = resolve_scene("family_flat")
    parts = build_episode(EpisodeSettings(vlm="oracle", max_steps=8), scene, seed=0)
    try:
        run_episode(parts.env, parts.agent, parts.backend, located_goal(scene, "oven"), max_steps=8,
                    out_dir=str(out), metadata={"scene": scene.name, "method": "vlmnav", "vlm": "oracle"})
    finally:
        parts.close()
    return out


def top_level_boxes(path: Path) -> list[str]:
    """The MP4's top-level box types in file order (ISO BMFF: 32-bit size, type; size 1: 64-bit)."""
    boxes, data = [], path.read_bytes()
    offset = 0
    while offset + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[offset:offset + 8])
        if size == 1:
            size = struct.unpack(">Q", data[offset + 8:offset + 16])[0]
        elif size == 0:
            size = len(data) - offset
        boxes.append(kind.decode("latin-1"))
        offset += size
    return boxes


def test_mp4_has_its_index_before_the_media_data(eval_run, tmp_path):
    run = open_run(eval_run)
    out = tmp_path / "episode.mp4"
    export_episode(run, run.episodes[0], out)
    boxes = top_level_boxes(out)
    assert "moov" in boxes and "mdat" in boxes, boxes
    assert boxes.index("moov") < boxes.index("mdat"), boxes


def test_gif_map_panel_holds_the_whole_path(long_run, tmp_path):
    episode = open_run(long_run).episodes[0]
    points = path_points(episode)
    last = points[-1]
    assert max(max(abs(x - last[0]), abs(y - last[1])) for x, y in points) > 4.5  # beyond the stored window
    out = tmp_path / "episode.gif"
    export_gif(episode, out)
    with Image.open(out) as gif:
        gif.seek(gif.n_frames - 2)  # the last step's frame (the final one is the dimmed result)
        frame = np.asarray(gif.convert("RGB"))
    with Image.open(episode.steps[-1].images["annotated"]) as stored:
        left = round(stored.width * FRAME_HEIGHT / stored.height)
    panel = frame[:FRAME_HEIGHT, left:left + FRAME_HEIGHT]
    assert panel.shape[:2] == (FRAME_HEIGHT, FRAME_HEIGHT)
    # Every recorded pose projects inside the panel, with room to spare ...
    geometry = panel_geometry(episode, FRAME_HEIGHT)
    for x, y in points:
        px, py = geometry.to_px(x, y)
        assert 4 <= px <= FRAME_HEIGHT - 4 and 4 <= py <= FRAME_HEIGHT - 4, (x, y, px, py)
    # ... the path's pixels are there, at the start and along the way, and touch no edge of the panel.
    path = path_pixels(panel)
    assert path.sum() > 50
    for x, y in (points[0], points[len(points) // 2]):
        px, py = (round(v) for v in geometry.to_px(x, y))
        assert path[max(0, py - 4):py + 5, max(0, px - 4):px + 5].any(), (x, y)
    edges = np.concatenate([path[:, :3].ravel(), path[:, -3:].ravel(), path[:3, :].ravel(), path[-3:, :].ravel()])
    assert not edges.any()


def test_gif_past_its_step_limit_is_refused_in_one_line(eval_run, tmp_path):
    episode = open_run(eval_run).episodes[0]
    with pytest.raises(UserError, match=r"at most 1 steps .* --steps A:B"):
        export_gif(episode, tmp_path / "x.gif", limits=ExportLimits(gif_max_steps=1))
    assert not (tmp_path / "x.gif").exists()


def test_html_past_its_size_limit_is_refused_before_it_is_built(eval_run, tmp_path):
    run = open_run(eval_run)
    with pytest.raises(UserError, match=r"over the 0 MB limit"):
        export_html(run, run.episodes[0], tmp_path / "x.html", limits=ExportLimits(html_max_bytes=1000))
    assert not (tmp_path / "x.html").exists()


def test_export_cli_parts_and_progress(long_run, tmp_path):
    """--steps A:B exports a part; a part past the GIF's limit is refused in one line, exit 2."""
    done = run_cli("export", str(long_run), "--steps", "2:5", "--out", str(tmp_path / "part.gif"))
    assert done.returncode == 0, done.stderr
    assert "gif episode steps 2-4" in done.stderr and "%|" in done.stderr  # tqdm's bar on stderr
    with Image.open(tmp_path / "part.gif") as gif:
        assert gif.n_frames == 3 + 1
    bad = run_cli("export", str(long_run), "--steps", "5:2", "--out", str(tmp_path / "bad.gif"))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--steps" in bad.stderr
    mismatch = run_cli("export", str(long_run), "--format", "mp4", "--out", str(tmp_path / "bad.gif"))
    assert mismatch.returncode == 2 and mismatch.stderr.count("\n") == 1 and "*.mp4" in mismatch.stderr
    assert not (tmp_path / "bad.gif").exists()


def launch(playwright, extra_args=()):
    return playwright.chromium.launch(executable_path=chromium_path(), args=[*CHROMIUM_ARGS, *extra_args])


def open_offline(browser, page_path: Path):
    context = browser.new_context(viewport={"width": 1200, "height": 1400})
    context.route("**/*", lambda route: route.continue_() if route.request.url.startswith("file://") else route.abort())
    page = context.new_page()
    page.goto(page_path.as_uri())
    return context, page


@pytest.mark.browser
@pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)")
def test_html_3d_view_draws_with_software_webgl_or_says_it_needs_webgl(episode_run, tmp_path):
    from playwright.sync_api import sync_playwright

    run = open_run(episode_run)
    out = tmp_path / "episode.html"
    export_html(run, run.episodes[0], out)
    with sync_playwright() as playwright:
        browser = launch(playwright)  # --disable-gpu: WebGL, if any, is software (SwiftShader)
        try:
            context, page = open_offline(browser, out)
            page.frame_locator("#scene3d").locator("canvas").first.wait_for(timeout=60_000)
            assert page.evaluate("() => document.body.dataset.webgl") == "1"
            assert page.locator("#needs-webgl").is_hidden()
            box = page.locator("#scene3d")
            box.scroll_into_view_if_needed()
            # Not blank: the apartment is drawn (many colours, not one background).
            drawn = None
            for _ in range(40):
                page.wait_for_timeout(500)
                shot = np.asarray(Image.open(io.BytesIO(box.screenshot())).convert("RGB"))
                drawn = len(np.unique(shot.reshape(-1, 3) // 16, axis=0))
                if drawn > 40:
                    break
            assert drawn > 40, drawn
            context.close()
        finally:
            browser.close()
        browser = launch(playwright, ["--disable-3d-apis"])  # no WebGL at all
        try:
            context, page = open_offline(browser, out)
            page.wait_for_function("() => document.body.dataset.webgl === '0'", timeout=10_000)
            assert page.locator("#scene3d").count() == 0
            message = page.locator("#needs-webgl")
            assert message.is_visible() and "needs WebGL" in message.inner_text()
            context.close()
        finally:
            browser.close()
