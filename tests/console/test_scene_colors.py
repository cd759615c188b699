"""The 3D view draws the console's colours as named: a real viser server, headless Chromium, and
renders from above taken by the page itself (viser's get_render). viser 1.1.1 draws arrow
colours and per-vertex line colours as linear RGB; without scene_view's conversion the red
candidate arrows came out pink and the blue trajectory nearly white."""

from __future__ import annotations

import time

import numpy as np
import pytest

from vlmnav_app.testing.browser import chromium_path, headless_chromium, wait_connected
from vlmnav_app.web.scene_view import CANDIDATE_COLOR, TRAJECTORY_COLOR, VLM_CHOICE_COLOR, SceneView, as_drawn
from vlmnav_app.web.view_state import CandidateView

pytestmark = pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
LOOK_DOWN = (0.0, 1.0, 0.0, 0.0)  # OpenCV camera (z forward) turned to face -z, image up = +y


def test_as_drawn_is_the_srgb_to_linear_curve():
    assert as_drawn((0, 255, 128)).tolist() == [0, 255, 55]


@pytest.fixture(scope="module")
def view_in_a_browser():
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    view = SceneView(server)
    with headless_chromium(viewport=(800, 600)) as page:
        page.goto(f"http://127.0.0.1:{server.get_port()}")
        wait_connected(page)
        page.wait_for_function("() => Object.keys(window.__viserSceneTree?.getState() || {}).length > 3")
        deadline = time.monotonic() + 30
        while not server.get_clients() and time.monotonic() < deadline:
            time.sleep(0.05)  # the page's connection reaches the server's registry a moment later
        (client,) = server.get_clients().values()
        yield view, client, page
    server.stop()


def applied(view, page, node: str, visible: bool = True) -> None:
    """Until the page holds the scene update (get_render goes through another buffer than the
    scene's messages and could overtake them)."""
    view.server.flush()
    page.wait_for_function(
        "([name, visible]) => { const n = window.__viserSceneTree.getState()[name];"
        " return n !== undefined && n.visibility === visible; }",
        arg=[node, visible], timeout=30_000)
    page.wait_for_timeout(300)  # and drawn: the settle frames after a scene change


def render_above(client, x: float, y: float) -> np.ndarray:
    """What is drawn around (x, y) seen from 2 m above: the opaque pixels' RGB, (N, 3)."""
    image = client.get_render(240, 240, wxyz=LOOK_DOWN, position=(x, y, 2.0), fov=0.8,
                              transport_format="png", timeout=60)
    rgba = np.asarray(image)
    return rgba[rgba[..., 3] > 250][:, :3].astype(int)


def test_the_trajectory_is_drawn_in_its_colour(view_in_a_browser):
    view, client, page = view_in_a_browser
    view.show_trajectory([(4.0, 0.0), (4.4, 0.0), (4.8, 0.1)])  # created: one colour
    view.show_trajectory([(4.0, 0.0), (4.4, 0.0), (4.8, 0.1), (5.0, 0.3)])  # updated in place
    applied(view, page, "/trajectory")
    pixels = render_above(client, 4.5, 0.15)
    assert len(pixels) > 100, "the trajectory was not drawn"
    assert np.abs(np.median(pixels, axis=0) - TRAJECTORY_COLOR).max() < 40, np.median(pixels, axis=0)


def test_candidate_arrows_are_red_and_the_vlms_choice_yellow(view_in_a_browser):
    view, client, page = view_in_a_browser
    candidates = (CandidateView(1, 0.0, 1.2, "1"), CandidateView(2, 1.2, 1.2, "2"))
    view.show_candidates((-5.0, 0.0, 0.0), candidates, vlm_action=candidates[1])
    applied(view, page, "/candidates/arrows")
    red = render_above(client, -4.3, 0.0)  # arrow 1 runs along +x from (-4.8, 0) to (-3.8, 0)
    red = red[(red[:, 0] > red[:, 2] + 40)]  # its pixels (not the white label)
    assert len(red) > 50, "the candidate arrow was not drawn"
    r, g, b = np.median(red, axis=0)
    # As named, (220, 40, 40) lit from above; converted twice or not at all it is pink (g ~ 150).
    assert r > 2.5 * g and r > 2.5 * b, (r, g, b, CANDIDATE_COLOR)
    yellow = render_above(client, -5.0 + 0.8 * np.cos(1.2), 0.8 * np.sin(1.2))
    yellow = yellow[(yellow[:, 1] > yellow[:, 2] + 60)]
    assert len(yellow) > 50, "the VLM's arrow was not drawn"
    r, g, b = np.median(yellow, axis=0)
    assert r > 2.5 * b and g > 2.0 * b, (r, g, b, VLM_CHOICE_COLOR)
