"""The console on a mesh home in real headless Chromium: the home loads (3D view without its
ceiling), a browser steps an episode towards a goal named by an annotator's raw word ("couch"),
and a screenshot is kept for a person to look at (test-output/console/mesh_home.png)."""

from __future__ import annotations

import pytest

from tests.conftest import wait_until
from tests.console.test_browser import idle, open_console, open_tab, text_input, wait_images_changed
from tests.scenes.mesh_home_fixtures import write_hm3d_home
from vlmnav_app.testing.browser import chromium_path, headless_chromium, image_srcs

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]


def test_console_steps_an_episode_on_a_mesh_home(make_app, tmp_path, output_dir):
    home = write_hm3d_home(tmp_path / "homes", semantic="texture")
    app = make_app(scene=str(home), width=256, height=144)
    assert app.session.scene.mesh is not None
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Goal")
        goal_box = text_input(page, "Goal")
        goal_box.fill("the couch")  # the annotator's "couch" is the scene's sofa
        page.get_by_role("button", name="Set goal").click()
        wait_until(lambda: app.session.goal.category == "sofa", "the goal to be set")
        idle(app)
        open_tab(page, "Control")
        for index in range(2):
            before = image_srcs(page)
            page.get_by_role("button", name="Step", exact=True).click()
            wait_images_changed(page, before)
            wait_until(lambda: app.session.counters.steps == index + 1, f"step {index + 1}")
            idle(app)
        page.wait_for_timeout(1500)  # the 3D view's GLB and frustum drawn
        page.screenshot(path=str(output_dir / "mesh_home.png"))
        body = page.inner_text("body")
        assert "Traceback" not in body
    assert len(app.session.counters.trajectory) == 3
