"""`vlmnav-app export`: GIF and MP4 with one frame (group) per step that decode, and the HTML page
that plays to its end from file:// in real Chromium with every non-file request aborted."""

from __future__ import annotations

import base64

import av
import pytest
from PIL import Image

from vlmnav_app.testing.browser import chromium_path, headless_browser
from vlmnav_app.replay.cli import export_episode
from vlmnav_app.replay.export_mp4 import Mp4Settings
from vlmnav_app.replay.reader import open_run
from vlmnav_app.vlm.images import decode_jpeg

from tests.conftest import run_cli


def mean_abs(a, b) -> float:
    return float(abs(a.astype(int) - b.astype(int)).mean())


@pytest.mark.parametrize("fixture", ["eval_run", "console_run"])
def test_gif_has_one_frame_per_step_then_the_result(fixture, request, tmp_path):
    run = open_run(request.getfixturevalue(fixture))
    episode = run.episodes[-1]
    out = tmp_path / "episode.gif"
    assert export_episode(run, episode, out) == len(episode.steps) + 1
    with Image.open(out) as gif:
        assert gif.n_frames == len(episode.steps) + 1
        frames = []
        for index in range(gif.n_frames):
            gif.seek(index)
            frames.append(gif.convert("RGB").copy())
    # Frame i shows step i's stored annotated view (its top-left, scaled to the frame's height).
    for index, step in enumerate(episode.steps):
        path = step.images.get("annotated") or step.images["raw"]
        stored = Image.open(path).convert("RGB")
        height = 288
        width = round(stored.width * height / stored.height)
        expected = stored.resize((width, height))
        shown = frames[index].crop((0, 0, width, height))
        import numpy as np
        assert mean_abs(np.asarray(shown), np.asarray(expected)) < 12


def test_mp4_has_one_frame_group_per_step_and_decodes(eval_run, tmp_path):
    run = open_run(eval_run)
    episode = run.episodes[0]
    out = tmp_path / "episode.mp4"
    settings = Mp4Settings()
    written = export_episode(run, episode, out)
    assert written == len(episode.steps) * settings.frames_per_step + settings.result_frames
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
        assert stream.codec_context.name == "h264"
    assert len(frames) == written
    # Within a group the picture holds; between two steps it changes.
    groups = [frames[i * settings.frames_per_step:(i + 1) * settings.frames_per_step] for i in range(len(episode.steps))]
    for group in groups:
        assert max(mean_abs(group[0], f) for f in group) < 3
    assert any(mean_abs(a[0], b[0]) > 3 for a, b in zip(groups, groups[1:]))


def test_export_cli_says_what_it_wrote_and_refuses_bad_suffixes(eval_run, tmp_path):
    done = run_cli("export", str(eval_run), "--out", str(tmp_path / "x.gif"))
    assert done.returncode == 0 and "wrote" in done.stdout and (tmp_path / "x.gif").stat().st_size > 0
    bad = run_cli("export", str(eval_run), "--out", str(tmp_path / "x.avi"))
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "suffix" in bad.stderr
    missing = run_cli("export", str(eval_run), "--episode", "nope", "--out", str(tmp_path / "x.gif"))
    assert missing.returncode == 2 and "no episode 'nope'" in missing.stderr


def external_references(page: str) -> list[str]:
    """Every src/href of the page and of the documents in its iframes' srcdoc that could load
    something from outside (anything but data:, blob:, about: and #fragments)."""
    from html.parser import HTMLParser

    found = []

    class Parser(HTMLParser):
        def handle_starttag(self, tag, attrs):
            for name, value in attrs:
                if name in ("src", "href") and value and not value.startswith(("data:", "blob:", "about:", "#")):
                    found.append(f"<{tag} {name}={value[:80]}>")
                if name == "srcdoc" and value:
                    found.extend(external_references(value))

    Parser().feed(page)
    return found


def test_html_export_names_nothing_outside_itself(console_run, tmp_path):
    run = open_run(console_run)
    out = tmp_path / "episode.html"
    export_episode(run, run.episodes[0], out)
    page = out.read_text()
    assert external_references(page) == []
    assert "default-src 'none'" in page and 'id="scene3d"' in page  # the 3D view is in it


@pytest.mark.browser
@pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)")
@pytest.mark.parametrize("fixture", ["eval_run", "console_run"])
def test_html_export_plays_to_the_end_offline(fixture, request, tmp_path):
    run = open_run(request.getfixturevalue(fixture))
    episode = run.episodes[0]
    out = tmp_path / "episode.html"
    export_episode(run, episode, out)
    blocked = []
    with headless_browser() as browser:
        context = browser.new_context(viewport={"width": 1400, "height": 900})

        def route(route_):
            if route_.request.url.startswith("file://"):
                route_.continue_()
            else:
                blocked.append(route_.request.url)
                route_.abort()

        context.route("**/*", route)
        page = context.new_page()
        errors = []
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.goto(out.as_uri())
        page.select_option("#speed", "5")
        page.click("#play")
        page.wait_for_function("() => document.body.dataset.ended === '1'", timeout=30_000)
        shown = page.evaluate("() => ({annotated: document.getElementById('annotated').src,"
                              " result: document.getElementById('result').textContent,"
                              " position: document.getElementById('position').textContent,"
                              " play: document.getElementById('play').textContent})")
        page.wait_for_function("() => document.getElementById('play').textContent === 'Play'", timeout=5_000)
        # The 3D view: viser's static viewer inside the page draws its canvas, offline too.
        page.frame_locator("#scene3d").locator("canvas").first.wait_for(timeout=60_000)
        page.keyboard.press("ArrowLeft")
        back = page.evaluate("() => document.body.dataset.step")
        context.close()
    assert not blocked and not errors
    assert shown["position"] == f"{len(episode.steps)} / {len(episode.steps)}"
    assert shown["result"].startswith("Result: ")
    last = episode.steps[-1].images.get("annotated")
    if last is not None:  # the last image shown is the stored file, byte for byte
        assert base64.b64decode(shown["annotated"].split(",", 1)[1]) == last.read_bytes()
        decode_jpeg(last.read_bytes())
    assert back == str(len(episode.steps) - 2)


@pytest.mark.parametrize("host", ["0.0.0.0", "192.168.1.20", "lab-pc.local"])
def test_replay_refuses_to_serve_beyond_loopback(tmp_path, host):
    result = run_cli("replay", str(tmp_path), "--host", host)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "loopback only" in lines[0], result.stderr
