"""Issue 29, the console at a second look, in real headless Chromium: one console (oracle, a
320x180 camera) and one browser for the whole file, each test one presenter's path through it.

What if applies a typed FOV once, when complete; the lab opens on the current view and works
after the end; a typed goal says what it resolved to; teleop keys are queued; every place that
shows a STOP shows no arrow; controls that would only refuse are greyed out; the map drops the
candidates at the end; the Record tab shows its whole directory and says what it records; the
replay's wording ("by the oracle", "accepted by a human", one SUCCESS, a quoted episode id, an
answer block that fits); the 3D view's numbers are depth-tested and apart and the first camera
sees the agent; an unlocated image goal's texts agree."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, notifications, watch_notifications
from vlmnav_app.web.images import fit_width
from vlmnav_app.web.map_view import explored_map_image
from vlmnav_app.web.scene_view import CANDIDATE_COLOR, LABEL_MIN_GAP_M, VLM_CHOICE_COLOR, as_drawn
from vlmnav_app.testing.console import console_app
from vlmnav_app.web.view_state import UNLOCATED_ORACLE_NOTE, CandidateView
from vlmnav_app.scenes.goals import goal_instances, resolve_goal

from tests.conftest import wait_until
from tests.console.test_browser import idle, open_tab, png_file, text_input

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]
SLOW_S = 120  # the machine may be loaded: waits are generous, the work is small
LOAD_S = 300  # a page's first load (seconds of JavaScript in a headless browser sharing two cores)


@pytest.fixture(scope="module")
def app(tmp_path_factory):
    record = tmp_path_factory.mktemp("second_look") / "a-rather-long-directory-name-for-the-record-tab" / "rec"
    with console_app(width=320, height=180, sidebar_image_width=320, record_dir=record) as console:
        idle(console)
        yield console


@pytest.fixture(scope="module")
def browser():
    with headless_browser() as chromium:
        yield chromium


@pytest.fixture(scope="module")
def page(browser, app):
    """One tab for the whole file (opening one takes tens of seconds on a loaded machine)."""
    tab = new_page(browser, (1600, 1400))
    watch_notifications(tab)
    tab.goto(f"http://127.0.0.1:{app.server.get_port()}")
    tab.get_by_role("button", name="Step", exact=True).wait_for(timeout=LOAD_S * 1000)
    idle(app)
    yield tab
    tab.context.close()


def since(page, start: int) -> list[str]:
    return notifications(page)[start:]


def fresh(app, mode="auto"):
    assert app.set_mode(mode).result(SLOW_S)
    assert app.new_episode().result(SLOW_S)
    idle(app)


def test_what_if_applies_a_typed_fov_once_and_every_control_agrees(app, browser, page):
    fresh(app)
    start = len(notifications(page))
    open_tab(page, "What if")
    page.get_by_text("Reproduce these settings").first.wait_for(timeout=SLOW_S * 1000)
    idle(app)
    box = page.locator("xpath=//label[normalize-space(text())='Horizontal FOV (deg)']"
                       "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input[@type='text']")
    box.click()
    box.press("Control+a")
    box.press_sequentially("80", delay=60)  # a person typing: "8", then "80"
    wait_until(lambda: app.lab.whatif.applied is not None and app.lab.whatif.applied.hfov_deg == 80,
               "the typed FOV to apply", SLOW_S)
    idle(app)
    page.get_by_text("--hfov 80").first.wait_for(timeout=SLOW_S * 1000)
    page.wait_for_timeout(1500)  # anything still on its way arrives
    idle(app)
    assert not [n for n in since(page, start) if "outside" in n], since(page, start)  # "8" was never refused
    whatif = app.lab.whatif
    assert whatif.controls["hfov_deg"].value == 80 and whatif.applied.hfov_deg == 80
    assert box.input_value() == "80"
    assert "--hfov 80" in whatif.result.command
    shown = whatif.result.observation.intrinsics
    assert math.degrees(2 * math.atan(shown.width / (2 * shown.fx))) == pytest.approx(80, abs=0.5)
    # A value below the slider's real minimum, typed and left: raised to 60 everywhere, and said.
    box.press("Control+a")
    box.press_sequentially("8", delay=60)
    wait_until(lambda: whatif.applied.hfov_deg == 60, "a too-small FOV to be raised to 60", SLOW_S)
    idle(app)
    page.get_by_text("is below 60").first.wait_for(timeout=SLOW_S * 1000)
    wait_until(lambda: box.input_value() == "60", "the box to show 60", SLOW_S)
    assert whatif.controls["hfov_deg"].value == 60 and "--hfov 60" in whatif.result.command
    page.get_by_role("button", name="Paper defaults").click()
    wait_until(lambda: "--hfov" not in whatif.result.command, "Paper defaults", SLOW_S)
    idle(app)


def test_lab_follows_the_episode_goal_feedback_and_queued_teleop(app, browser, page):
    fresh(app)
    start = len(notifications(page))
    # A typed goal says what it resolved to, from the resolver.
    open_tab(page, "Goal")
    goal_box = text_input(page, "Goal")
    goal_box.fill("the couch")
    page.get_by_role("button", name="Set goal").click()
    count = len(goal_instances(app.session.scene, resolve_goal(app.session.scene, "the couch").goal))
    assert count >= 1
    page.get_by_text(f"sofa, {count} in this home").first.wait_for(timeout=SLOW_S * 1000)
    idle(app)

    # Five quick presses of J: five turns (queued, not "Busy, try again").
    open_tab(page, "Control")
    page.mouse.click(800, 700)
    moves = app.session.counters.teleop_moves
    for _ in range(5):
        page.keyboard.press("j")
        page.wait_for_timeout(60)
    wait_until(lambda: app.session.counters.teleop_moves == moves + 5, "five teleop turns", SLOW_S)
    idle(app)
    assert not [n for n in since(page, start) if n.startswith("Busy")], since(page, start)

    # Two steps, then the lab: it opens on the current view, not on step 0.
    for _ in range(2):
        assert app.step().result(SLOW_S)
    idle(app)
    observation = app.session.stepper.observation
    wait_until(lambda: app.lab.compare.shown_observation is observation, "the lab to follow the episode", SLOW_S)
    open_tab(page, "Compare")
    page.get_by_text("(step 2)").first.wait_for(timeout=SLOW_S * 1000)
    assert "moved on" not in page.inner_text("body")

    # After the end, the lab keeps working on the episode's last view.
    assert app.stop_here().result(SLOW_S)
    idle(app)
    assert app.session.counters.done
    for button, shows in (("Update to the current view", None), ("Ask all (each method's calls to the current backend)",
                                                                  "Backend's answer"),
                          ("Reveal outcomes (privileged)", "Outcomes revealed")):
        page.get_by_role("button", name=button).click()
        if shows:
            page.get_by_text(shows).first.wait_for(timeout=SLOW_S * 1000)
        idle(app)
    assert app.lab.compare.shown_observation is app.session.stepper.observation
    assert not [n for n in since(page, start) if n.startswith("Not done")], since(page, start)


def test_a_stop_shows_no_arrow_then_the_end_greys_out_and_the_replay_reads_right(app, browser, page):
    fresh(app)
    start = len(notifications(page))
    open_tab(page, "Control")
    assert app.step().result(SLOW_S)  # one step by the oracle (auto)
    idle(app)
    page.get_by_label("Mode", exact=True).first.click()
    page.get_by_role("option", name="Suggest (VLM proposes, you decide)").click()
    wait_until(lambda: app.session.mode == "suggest" and app.session.pending.vlm_choice is not None, "a suggestion", SLOW_S)
    idle(app)
    # Suggest mode: Run would only refuse, so it is greyed out.
    page.wait_for_function("() => [...document.querySelectorAll('button')].some("
                           "b => b.innerText.trim() === 'Run' && b.disabled)", timeout=SLOW_S * 1000)
    page.mouse.click(800, 700)
    for _ in range(60):  # accept the oracle's suggestions (Y) until it says STOP
        pending = app.session.pending
        if pending.vlm_choice == -1 or app.session.counters.done:
            break
        steps = app.session.counters.steps
        page.keyboard.press("y")
        wait_until(lambda: app.session.counters.steps == steps + 1, "Y to accept", SLOW_S)
        idle(app)
    assert app.session.pending.vlm_choice == -1, "the oracle never said STOP"
    page.get_by_text("says STOP").first.wait_for(timeout=SLOW_S * 1000)

    # Every place that shows the decision shows the STOP: no green arrow, no yellow arrow, no mark.
    pending = app.session.pending
    assert np.array_equal(app.panels.annotated.image, fit_width(pending.proposal.annotated, 320))
    assert pending.vlm_action is None
    colors = np.asarray(app.scene_view._arrows.colors).reshape(-1, 3)
    assert not (colors == as_drawn(VLM_CHOICE_COLOR)).all(axis=1).any()
    assert (colors == as_drawn(CANDIDATE_COLOR)).all(axis=1).all()
    assert "(VLM)" not in page.inner_text("body")

    # Accepting the STOP ends the episode: what would only refuse is greyed out, nothing is offered.
    page.keyboard.press("y")
    wait_until(lambda: app.session.counters.done, "the STOP to end the episode", SLOW_S)
    idle(app)
    page.get_by_text("Stopped: SUCCESS").first.wait_for(timeout=SLOW_S * 1000)
    for name in ("Step", "Run"):
        page.wait_for_function("(name) => [...document.querySelectorAll('button')].some("
                               "b => b.innerText.trim() === name && b.disabled)", arg=name, timeout=SLOW_S * 1000)
    page.get_by_text("No actions: the episode has ended").first.wait_for(timeout=SLOW_S * 1000)
    assert not page.get_by_role("button", name="-", exact=True).is_visible()
    agent = app.session.agent
    with_candidates = explored_map_image(agent, agent.last_proposal)
    assert not np.array_equal(app.panels.map.image, fit_width(with_candidates, 320))  # no arrows on the map

    # The Record tab: the whole directory, what the box records, what Open in replay does.
    open_tab(page, "Record")
    directory = str(app.session.recorder.directory)
    page.get_by_text("Record (every step and decision)").first.wait_for(timeout=SLOW_S * 1000)
    text = page.inner_text("body").replace("\n", "")
    assert directory.replace("\n", "") in text, "the record directory is shown whole"
    assert "link" in app.panels.open_replay.hint
    page.get_by_role("button", name="Open in replay").click()
    page.get_by_text("Open the replay").first.wait_for(timeout=SLOW_S * 1000)
    href = page.locator("a", has_text="Open the replay").first.get_attribute("href")
    page.screenshot(path="/tmp/second_look_record.png")

    replay = new_page(browser, (1600, 1400))
    replay.goto(href)
    replay.get_by_text("Export this episode").first.wait_for(timeout=SLOW_S * 1000)
    episode_id = app.record_share.launcher.app.run.episodes[-1].id
    app.record_share.launcher.app.select(episode_id)
    replay.get_by_text(f"'{episode_id}'").first.wait_for(timeout=SLOW_S * 1000)  # quoted for a shell
    replay.get_by_text("by the oracle").first.wait_for(timeout=SLOW_S * 1000)  # step 1, auto
    body = replay.inner_text("body")
    assert "by the VLM" not in body
    overflow = replay.evaluate("() => [...document.querySelectorAll('pre')].filter(p => p.offsetParent)"
                               ".map(p => p.scrollWidth - p.clientWidth)")
    assert overflow and max(overflow) <= 1, overflow  # the prompt and raw answer fit the panel
    app.record_share.launcher.app.show(1)
    replay.get_by_text("accepted by a human").first.wait_for(timeout=SLOW_S * 1000)
    app.record_share.launcher.app.show(len(app.record_share.launcher.app.episode.steps) - 1)
    replay.get_by_text("Result:").first.wait_for(timeout=SLOW_S * 1000)
    body = replay.inner_text("body")
    assert "SUCCESS" in body and "SUCCESS, success" not in body
    replay.screenshot(path="/tmp/second_look_replay.png")
    replay.context.close()
    assert not [n for n in since(page, start) if n.startswith("Not done")], since(page, start)


def test_the_3d_view_numbers_are_depth_tested_apart_and_the_first_view_sees_the_agent(app, browser, page):
    fresh(app)
    start = len(notifications(page))
    client = next(iter(app.server.get_clients().values()))
    wait_until(lambda: client.camera.position is not None, "the browser's camera", SLOW_S)
    x, y, _ = app.session.view().pose
    start = np.asarray(client.camera.position, float)[None]
    hits = app.session.stepper.env.world.cast_rays(start, np.array([[x, y, 0.9]]))
    fraction = float(np.asarray(hits.fraction)[0])
    assert fraction >= 0.98, f"a wall hides the agent from the first camera (hit at {fraction:.2f} of the way)"

    view = app.session.view()
    two = next(c for c in view.candidates if c.r > 0)
    beside = CandidateView(number=two.number, theta=two.theta + 0.03, r=two.r * 0.97)  # a PIVOT sample next to it
    app.scene_view.show_candidates(view.pose, view.candidates, beside)
    labels = [label for label in app.scene_view._labels if label.visible]
    assert len(labels) == len(view.candidates) + 1
    assert all(label.depth_test for label in labels)  # walls hide them
    points = np.array([label.position for label in labels])
    gaps = [np.linalg.norm(a - b) for i, a in enumerate(points) for b in points[i + 1:]]
    assert min(gaps) >= LABEL_MIN_GAP_M - 1e-6
    page.wait_for_timeout(1500)
    page.screenshot(path="/tmp/second_look_3d.png")


def test_an_unlocated_image_goal_says_one_thing(app, browser, page, tmp_path):
    fresh(app, mode="suggest")
    start = len(notifications(page))
    open_tab(page, "Goal")
    page.set_input_files("input[type=file]", str(png_file(tmp_path / "goal.png")))
    wait_until(lambda: app.session.goal.kind == "image", "the uploaded goal image", SLOW_S)
    idle(app)
    wait_until(lambda: app.session.pending.vlm_choice is not None, "a suggestion", SLOW_S)
    idle(app)
    open_tab(page, "Control")
    page.get_by_text(UNLOCATED_ORACLE_NOTE).first.wait_for(timeout=SLOW_S * 1000)
    page.wait_for_timeout(500)
    body = page.inner_text("body") + " ".join(since(page, start))
    assert "cannot help" not in body  # beside "the VLM suggests 1", it contradicted it
    page.screenshot(path="/tmp/second_look_image_goal.png")
