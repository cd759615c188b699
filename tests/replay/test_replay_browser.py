"""`vlmnav-app replay` in real headless Chromium: on an eval run and on a console recording,
moving the slider (and the arrow keys) shows exactly the stored images of that step."""

from __future__ import annotations

import hashlib

import pytest

from vlmnav_app.replay.app import replay_server
from vlmnav_app.testing.browser import chromium_path, headless_chromium, wait_connected
from vlmnav_app.replay.app import ReplayApp
from vlmnav_app.replay.reader import open_run

from tests.conftest import run_cli, wait_until

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

# The sha256 of the bytes behind every <img> the page shows, by the image's label.
IMAGE_HASHES_JS = """async () => {
  const out = {};
  for (const img of document.querySelectorAll('img')) {
    let node = img, label = '';
    for (let d = 0; node && d < 6 && !label; d++, node = node.parentElement) {
      label = ((node.innerText || '').trim().split('\\n')[0]) || '';
    }
    const src = img.getAttribute('src') || '';
    if (!label || !src.startsWith('blob:')) continue;
    let bytes;
    try { bytes = await (await fetch(src)).arrayBuffer(); }
    catch (error) { continue; }  // the image changed meanwhile: viser revoked that blob URL
    const digest = await crypto.subtle.digest('SHA-256', bytes);
    out[label] = Array.from(new Uint8Array(digest)).map((b) => b.toString(16).padStart(2, '0')).join('');
  }
  return out;
}"""
ANNOTATED = "What the VLM saw (annotated; executed arrow highlighted)"
MAP = "Explored map (top-down)"


def sha(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def stored(step) -> dict[str, str]:
    return {label: sha(step.images[kind]) for label, kind in ((ANNOTATED, "annotated"), (MAP, "map"))
            if kind in step.images}


def shown_matches(page, expected: dict[str, str]) -> bool:
    hashes = page.evaluate(IMAGE_HASHES_JS)
    return all(hashes.get(label) == digest for label, digest in expected.items())


def set_slider(page, value: int, maximum: int) -> None:
    """Click the Step slider's track where `value` lies (1-based), as a person drags it."""
    track = page.locator(".mantine-Slider-track").first  # the Step slider comes before Speed's
    box = track.bounding_box()
    fraction = (value - 1) / (maximum - 1)
    page.mouse.click(box["x"] + fraction * box["width"], box["y"] + box["height"] / 2)


@pytest.fixture
def replay():
    apps = []

    def open_(path):
        app = ReplayApp(open_run(path), server=replay_server("127.0.0.1", 0))
        apps.append(app)
        return app

    yield open_
    for app in apps:
        app.close()


@pytest.mark.parametrize("fixture", ["eval_run", "console_run"])
def test_the_slider_shows_exactly_the_stored_images_of_each_step(fixture, request, replay):
    app = replay(request.getfixturevalue(fixture))
    episode = app.episode
    steps = [s for s in episode.steps if {"annotated", "map"} <= set(s.images)]
    assert len(steps) >= 3
    with headless_chromium() as page:
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.get_by_text("Replay · Step 1/").first.wait_for(timeout=30_000)
        wait_until(lambda: shown_matches(page, stored(episode.steps[0])), "step 1's stored images")
        for position in (2, len(episode.steps) - 1, 1):
            step = episode.steps[position]
            if step not in steps:
                continue
            set_slider(page, position + 1, len(episode.steps))
            wait_until(lambda: app.position == position, f"the server at step {position + 1}")
            wait_until(lambda: shown_matches(page, stored(step)), f"step {position + 1}'s stored images")
            page.get_by_text(f"Replay · Step {position + 1}/{len(episode.steps)}").first.wait_for()
            # ...and not those of the step before (the test can tell steps apart).
            before = stored(episode.steps[position - 1])
            if before and before != stored(step):
                assert not shown_matches(page, before)
        page.mouse.click(800, 600)  # the 3D view has the focus: the arrow keys step
        page.keyboard.press("ArrowRight")
        wait_until(lambda: app.position == 2, "right arrow: one step on")
        wait_until(lambda: shown_matches(page, stored(episode.steps[2])), "step 3's stored images")
        page.keyboard.press("ArrowLeft")
        wait_until(lambda: app.position == 1, "left arrow: one step back")


def test_play_runs_to_the_end_and_shows_the_result(eval_run, replay):
    app = replay(eval_run)
    with headless_chromium() as page:
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.get_by_role("button", name="Play").click()
        wait_until(lambda: app.position == len(app.episode.steps) - 1 and not app._playing.is_set(), "the end")
        page.get_by_text("Result:").first.wait_for(timeout=10_000)
        page.get_by_role("button", name="Play").wait_for()  # back to Play at the end


def test_picking_another_episode_shows_its_first_step(eval_run, replay):
    app = replay(eval_run)
    second = app.run.episodes[1]
    with headless_chromium() as page:
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.get_by_label("Episode", exact=True).first.click()
        page.get_by_role("option", name=second.id).click()
        wait_until(lambda: app.episode is second and app.position == 0, "the second episode")
        wait_until(lambda: shown_matches(page, stored(second.steps[0])), "its stored images")


def test_replay_of_a_directory_that_is_no_run_is_one_line(tmp_path):
    done = run_cli("replay", str(tmp_path), "--port", "0")
    assert done.returncode == 2 and done.stderr.strip().count("\n") == 0 and "not a run to replay" in done.stderr


def test_the_replay_says_the_software_webgl_note_in_its_own_words(eval_run, replay):
    """The web shell's reworded toast (web/browser_notes.py) reached the console only: the replay
    showed viser's "check that hardware acceleration is enabled" over its 3D view."""
    from vlmnav_app.web.browser_notes import TITLE, VISER_TITLE

    app = replay(eval_run)
    toasts = '[class*="Notification-root"]'
    with headless_chromium() as page:
        page.goto(f"http://127.0.0.1:{app.server.get_port()}")
        wait_connected(page)
        page.locator(toasts, has_text=TITLE).first.wait_for(timeout=30_000)
        assert page.locator(toasts, has_text=VISER_TITLE).count() == 0
