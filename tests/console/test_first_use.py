"""What a new user trips over in the first minutes (issue 11), each driven in real headless
Chromium as a person would: keys, buttons, dropdowns, and what the page then says."""

from __future__ import annotations

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_chromium
from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl

from tests.conftest import run_cli, wait_until
from tests.console.test_browser import idle, open_console, open_tab, text_input

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]


def body(page) -> str:
    return page.inner_text("body")


def wait_text(page, text: str) -> None:
    page.get_by_text(text).first.wait_for(timeout=30_000)


def press(page, app, key: str) -> None:
    """A hotkey with the focus on the 3D view (not in a text box), then wait for its job."""
    page.mouse.click(800, 600)
    page.keyboard.press(key)
    page.wait_for_timeout(200)
    idle(app)


def accept_with_y(page, app) -> None:
    """Y accepts the VLM's suggestion: one more step."""
    steps = app.session.counters.steps
    press(page, app, "y")
    wait_until(lambda: app.session.counters.steps == steps + 1, "Y to accept")


def record_on(page, app) -> None:
    """Tick the Record tab's box (the tab must be open) and wait until recording is on."""
    page.get_by_label("Record (every step and decision)").check()
    wait_until(lambda: app.session.recording, "recording on")
    idle(app)


def choose_mode(page, app, label: str, mode: str) -> None:
    open_tab(page, "Control")
    page.get_by_label("Mode", exact=True).first.click()
    page.get_by_role("option", name=label).click()
    wait_until(lambda: app.session.mode == mode, f"mode {mode}")
    idle(app)


def headline(page) -> str:
    return " | ".join(page.locator("h3").all_inner_texts())


def test_teleop_does_not_use_the_step_budget(make_app):
    """Item 1: four teleop moves (J, L, I, I) leave the step counter at 0 and are shown apart."""
    app = make_app()
    with headless_chromium() as page:
        open_console(page, app)
        for key in ("j", "l", "i", "i"):
            moves = len(app.session.counters.trajectory)
            press(page, app, key)
            wait_until(lambda: len(app.session.counters.trajectory) == moves + 1, f"teleop {key}")
        wait_text(page, "teleop moves 4")
        text = body(page)
    assert "Step 0/40" in text
    assert app.session.counters.steps == 0 and app.session.counters.teleop_moves == 4


def test_leaving_suggest_mode_clears_its_suggestion(make_app):
    """Item 2: Suggest -> Manual must not keep "the VLM suggests N: Enter / Y accepts"."""
    app = make_app()
    with headless_chromium() as page:
        open_console(page, app)
        choose_mode(page, app, "Suggest (VLM proposes, you decide)", "suggest")
        wait_text(page, "Enter / Y accepts")
        choose_mode(page, app, "Manual (you pick)", "manual")
        page.wait_for_timeout(500)
        text = body(page)
    assert "Enter / Y accepts" not in text and "suggests" not in text


def test_last_step_shows_what_was_executed_and_the_vlms_choice(make_app):
    """Item 3: after an override, "Last step" names the executed action and the VLM's."""
    app = make_app()
    with headless_chromium() as page:
        open_console(page, app)
        app.session.ask_vlm()  # so the test knows the VLM's choice before overriding it
        pending = app.session.pending
        vlm = pending.vlm_choice
        other = next(c.number for c in pending.candidates if c.number != vlm)
        press(page, app, str(other))
        wait_until(lambda: app.session.counters.steps == 1, "the override")
        wait_text(page, "Last step:")
        text = body(page)
    assert f"Last step: executed action {other} (your choice); the VLM chose {vlm}" in text


def test_record_tab_counts_only_recorded_decisions(make_app, tmp_path):
    """Item 4: two decisions before recording is on, one after: the tab says 1 recorded."""
    app = make_app(record_dir=tmp_path / "rec", mode="suggest")
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Record")
        page.get_by_label("Record (every step and decision)").uncheck()
        wait_until(lambda: not app.session.recording, "recording off")
        idle(app)
        for _ in range(2):
            accept_with_y(page, app)
        open_tab(page, "Record")
        record_on(page, app)
        accept_with_y(page, app)
        open_tab(page, "Record")
        wait_text(page, "1 decision recorded")
        text = body(page)
    rows, _ = read_jsonl(tmp_path / "rec" / DECISIONS_FILE)
    assert len(rows) == 1
    assert "This session (recorded or not): top-1 agreement 3/3" in text


def test_report_reads_an_auto_mode_recording_with_no_decisions(make_app, tmp_path):
    """Item 5: a console recording in auto mode writes no decision; `report` says 0 decisions and
    the episode it holds, instead of "not a console record directory"."""
    directory = tmp_path / "rec"
    app = make_app(record_dir=directory)
    with headless_chromium() as page:
        open_console(page, app)
        for index in range(2):
            page.get_by_role("button", name="Step", exact=True).click()
            wait_until(lambda: app.session.counters.steps == index + 1, f"step {index + 1}")
            idle(app)
        open_tab(page, "Episode")
        page.get_by_role("button", name="New episode").click()  # the first one is written, abandoned
        wait_until(lambda: app.session.counters.steps == 0, "the new episode")
        idle(app)
    result = run_cli("report", str(directory))
    assert result.returncode == 0, result.stderr
    assert "0 decisions, 1 episode (0 successful)" in result.stdout


def test_report_reads_a_record_directory_the_console_just_created(make_app, tmp_path):
    """Item 5, before any episode ended: only images/ is there; still a recording."""
    app = make_app(record_dir=tmp_path / "fresh")
    result = run_cli("report", str(app.session.recorder.directory))
    assert result.returncode == 0, result.stderr
    assert "0 decisions, 0 episodes" in result.stdout


def test_status_says_what_success_needs(make_app):
    """Item 6: the figure is the distance to the success region, and the page says so, with the
    distance to the object and whether the agent is inside; a stop outside it is a FAILURE."""
    app = make_app()
    with headless_chromium() as page:
        open_console(page, app)
        wait_text(page, "Success region (within 1 m of the object and in view): outside")
        to_object = app.session.stepper.distance_to_object()
        assert f"object {to_object:.2f} m away" in body(page)
        press(page, app, "k")
        wait_text(page, "Stopped: FAILURE")
        text = body(page)
    assert "outside" in text and "distance to goal" not in text


def test_status_shows_running_not_ready_during_run(make_app):
    """Item 7: while Run steps, the headline never reads "Ready"."""
    app = make_app()
    with headless_chromium() as page:
        open_console(page, app)
        page.get_by_role("button", name="Run", exact=True).click()
        wait_until(lambda: app.running and app.session.counters.steps >= 1, "Run to take a step")
        seen = set()
        for _ in range(30):
            if not app.running:
                break
            seen.add(headline(page))
            page.wait_for_timeout(50)
        app.pause()
        idle(app)
        assert seen and not any("Ready" in h for h in seen), seen
        assert any("Running" in h for h in seen), seen
        # After Pause: Ready, or Stopped when Run reached the end of the episode; never Running.
        wait_until(lambda: "Running" not in headline(page) and headline(page), "the headline after Pause")
        assert any(word in headline(page) for word in ("Ready", "Stopped")), headline(page)


def test_an_uploaded_image_is_located_by_the_object_a_person_picks(make_app):
    """Item 11 (and 8: the text box is cleared): an uploaded view of an object of the scene is
    not located until the user says which object it shows; then distance and success are known,
    and the VLM still gets only the image."""
    from vlmnav_app.web.static_files import static_dir
    from vlmnav_app.scenes.goals import object_choices

    app = make_app(scene="compact_flat")
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Goal")
        page.locator("xpath=//label[normalize-space(text())='Goal']"
                     "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input").fill("sofa")
        page.set_input_files("input[type=file]", str(static_dir() / "goals" / "compact_flat__tv_1.jpg"))
        wait_text(page, "Image goal not located.")  # said before any step
        wait_until(lambda: app.session.goal.kind == "image", "the uploaded goal")
        idle(app)
        assert not app.session.stepper.located and app.session.counters.steps == 0
        page.get_by_label("Pick an object of this scene").first.click()
        offered = page.get_by_role("option").all_inner_texts()
        label = next(label for label, obj in object_choices(app.session.scene).items() if obj.id == "tv_1")
        assert label in offered and not any("_1" in text for text in offered)  # no instance ids shown
        page.get_by_role("option", name=label, exact=True).click()
        page.get_by_role("button", name="Use picked object").click()
        wait_until(lambda: app.session.goal.instance_id == "tv_1", "the picked object")
        idle(app)
        wait_text(page, "Goal: image of a tv")
        page.get_by_text("Image goal not located.").wait_for(state="hidden")
        text = body(page)
        goal_box = page.locator("xpath=//label[normalize-space(text())='Goal']"
                                "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input").input_value()
    goal = app.session.goal
    assert goal.kind == "image" and goal.image is not None and app.session.stepper.located
    assert "Success region (within 1 m of the object and in view)" in text and "n/a" not in text.split("Success region")[1][:60]
    assert "tv_1" not in text.split("Goal:")[1][:40]  # the instance id is ground truth, not shown
    assert goal_box == ""


def test_after_the_episode_ends_the_agent_view_shows_no_arrows(make_app):
    """Item 8: once stopped nothing is offered, so the image is the camera's, without arrows."""
    import numpy as np

    app = make_app()
    app.stop_here().result()
    view = app.session.view()
    assert view.status == "stopped" and not view.candidates
    assert np.array_equal(view.annotated_image, view.raw_image)


def test_an_example_image_of_another_scene_refits_the_open_tabs_camera(make_app):
    """Item 8: choosing an example goal image loads its scene; an open tab's 3D camera is
    framed on the new scene (it kept the old scene's framing and cut the new one off)."""
    import numpy as np

    app = make_app()
    example = next(e for e in app._examples.values() if e.scene != app.session.scene_name)
    with headless_chromium() as page:
        open_console(page, app)
        wait_until(lambda: len(app.server.get_clients()) == 1, "the tab to connect")
        open_tab(page, "Goal")
        page.get_by_label("Example goal image").first.click()
        page.get_by_role("option", name=example.name).click()
        page.get_by_role("button", name="Use example image").click()
        wait_until(lambda: app.session.scene_name == example.scene, "the example's scene")
        idle(app)
        x0, y0, x1, y1 = app.session.scene.bounds()
        centre = np.array([(x0 + x1) / 2, (y0 + y1) / 2, 0.0])
        client = next(iter(app.server.get_clients().values()))
        wait_until(lambda: np.allclose(client.camera.look_at, centre, atol=0.05), "the camera to be refit")


def test_prompt_text_is_wrapped_to_the_panel_and_loses_nothing():
    """Item 9: viser's code blocks do not wrap; the console wraps prompts and answers itself."""
    from vlmnav_app.web.widgets import CODE_WRAP_CHARS, wrap_lines

    prompt = "TASK: NAVIGATE TO the nearest SOFA, " * 8 + "\n\n" + "x" * 150
    wrapped = wrap_lines(prompt)
    assert all(len(line) <= CODE_WRAP_CHARS for line in wrapped.split("\n"))
    assert "".join(wrapped.split()) == "".join(prompt.split()) and "\n\n" in wrapped


def test_the_control_tab_shows_only_what_the_mode_uses(make_app):
    """Item 13: "Manual: still ask the VLM" only in manual mode; Step and Run off there."""
    app = make_app()
    with headless_chromium() as page:
        open_console(page, app)
        box = page.get_by_text("Manual: still ask the VLM (for comparison)")
        box.wait_for(state="hidden")
        choose_mode(page, app, "Manual (you pick)", "manual")
        box.wait_for(state="visible")
        step = page.get_by_role("button", name="Step", exact=True)
        run = page.get_by_role("button", name="Run", exact=True)
        wait_until(lambda: step.is_disabled() and run.is_disabled(), "Step and Run to be off in manual mode", 10)
        choose_mode(page, app, "Auto (VLM acts)", "auto")
        box.wait_for(state="hidden")
        wait_until(lambda: step.is_enabled() and run.is_enabled(), "Step and Run back in auto mode", 10)


def test_commands_do_not_print_pybullets_banner(tmp_path):
    """Item 13: the "pybullet build time" banner is not a command's output."""
    result = run_cli("episode", "--scene", "compact_flat", "--goal", "bed", "--vlm", "oracle",
                     "--max-steps", "1", "--out", str(tmp_path / "ep"))
    assert result.returncode == 0, result.stderr
    assert "pybullet build time" not in result.stdout + result.stderr
    assert "episode: scene compact_flat" in result.stderr  # the progress lines still come


def test_recording_is_shown_outside_the_record_tab(make_app, tmp_path):
    """Item 13: while recording, the status (above every tab) says so."""
    app = make_app(record_dir=tmp_path / "rec")
    with headless_chromium() as page:
        open_console(page, app)
        wait_text(page, "● REC")
        open_tab(page, "Record")
        page.get_by_label("Record (every step and decision)").uncheck()
        wait_until(lambda: not app.session.recording, "recording off")
        idle(app)
        page.get_by_text("● REC").first.wait_for(state="hidden")


def test_the_scenes_goal_categories_are_one_click_each(make_app):
    """Item 12: the Goal tab offers the scene's goal categories as buttons; one click sets it."""
    from vlmnav_app.console.app import goal_category_labels

    app = make_app(scene="compact_flat")
    labels = goal_category_labels(app.session.scene)
    other = next(label for label in labels if label != app.session.goal.text)
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Goal")
        page.get_by_text("Goals in this scene (click one)").wait_for()
        page.get_by_role("button", name=other, exact=True).click()
        wait_until(lambda: app.session.goal.text == other, "the clicked goal")
        idle(app)
        wait_text(page, f"Goal: {other}")


def test_example_descriptions_are_one_click_each(make_app):
    """Item 12: beside the categories, a few example descriptions of this scene's objects; one
    click types it into the box and sets it, located as that very object."""
    from vlmnav_app.scenes.goals import example_descriptions

    app = make_app(scene="compact_flat")
    examples = example_descriptions(app.session.scene)
    assert len(examples) >= 2
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Goal")
        page.get_by_text("Or describe one object (click an example)").wait_for()
        page.get_by_role("button", name=examples[1], exact=True).click()
        wait_until(lambda: app.session.goal.text == examples[1], "the clicked description")
        idle(app)
        wait_text(page, f"Goal: {examples[1]}")
        goal_box = page.locator("xpath=//label[normalize-space(text())='Goal']"
                                "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input").input_value()
    assert goal_box == examples[1] and app.session.stepper.located


def test_no_label_a_user_sees_shows_an_instance_id(make_app):
    """Item 8/13: the example-goal dropdown read "sofa (sofa_1)", the object picker "tv_1: ...":
    instance ids are ground truth, not words for a person."""
    from vlmnav_app.web.static_files import static_dir

    app = make_app(scene="compact_flat")
    ids = {obj.id for obj in app.session.scene.objects}
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Goal")
        page.get_by_label("Example goal image").first.click()
        offered = page.get_by_role("option").all_inner_texts()
        page.keyboard.press("Escape")
        app.upload_goal((static_dir() / "goals" / "compact_flat__tv_1.jpg").read_bytes()).result()
        idle(app)
        page.get_by_label("Pick an object of this scene").first.click()
        offered += page.get_by_role("option").all_inner_texts()
        text = body(page)
    assert len(offered) > 10
    shown = [label for label in offered if any(i in label for i in ids)]
    assert not shown, shown
    assert not any(i in text for i in ids)


def contains(image, part) -> bool:
    """`part` is a tile of `image` at full width (below its caption band, pixel for pixel)."""
    import numpy as np

    h = part.shape[0]
    lower = part[h // 3:]
    return image.shape[1] == part.shape[1] and any(
        np.array_equal(image[top + h // 3: top + h], lower) for top in range(image.shape[0] - h + 1))


def test_after_a_first_yes_the_agent_view_shows_what_the_vlm_answered_on(make_app):
    """vlmnav's two-stage stop: after a first yes the VLM answers on a redraw with the
    confirmation moves. The agent view showed the original proposal; it must show the redraw
    (the VLM's choice in green) and, while a person chooses, the numbers the buttons offer."""
    app = make_app(scene="compact_flat", seed=5, mode="suggest")
    session = app.session
    session.prepare_suggestion()
    while session.pending.decision is None or session.pending.decision.redraw is None:
        assert not session.counters.done and session.counters.steps < 30, "no first yes in this episode"
        session.accept()
    pending = session.pending
    view = session.view()
    assert contains(view.annotated_image, pending.decision.annotated_chosen)  # what the VLM answered on
    assert contains(view.annotated_image, pending.proposal.annotated)  # what the buttons' numbers are
    assert "confirmation" in view.pipeline_images  # the Pipeline tab's fifth stage
    assert pending.decision.redraw.action_prompt in view.prompt  # and the question it was asked


def test_the_record_tab_records_to_a_per_user_folder_not_the_working_directory(make_app, tmp_path, monkeypatch):
    """Item 13: the Record toggle wrote recordings/ into whatever directory the console was
    started from; by default it now writes to the per-user data folder, which the tab shows."""
    work, data = tmp_path / "work", tmp_path / "data"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.delenv("VLMNAV_RECORDINGS", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(data))
    home = data / "vlmnav-console" / "recordings"
    app = make_app(mode="suggest")
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Record")
        shown = text_input(page, "Record directory").input_value()
        record_on(page, app)
        accept_with_y(page, app)
    assert shown == str(home)
    rows, _ = read_jsonl(home / DECISIONS_FILE)
    assert len(rows) == 1
    assert list(work.iterdir()) == []


def test_serve_says_where_the_record_tab_writes(tmp_path):
    """Printed at start, with how to change it."""
    import os
    import signal

    from tests.conftest import REPO, start_cli

    env = dict(os.environ, VLMNAV_RECORDINGS=str(tmp_path / "mine"))
    process = start_cli("serve", "--port", "0", "--vlm", "oracle", env=env, cwd=REPO)
    try:
        lines = []
        for line in process.stdout:
            lines.append(line)
            if "Ctrl+C" in line:
                break
    finally:
        process.send_signal(signal.SIGINT)
        process.wait(timeout=60)
    assert any(str(tmp_path / "mine") in line and "--record DIR" in line for line in lines), lines


def test_viser_software_webgl_toast_is_said_once_in_the_consoles_words(make_app):
    """Item 13: viser's "Software WebGL rendering detected" toast sat over the 3D view on every
    load (never closing). Headless Chromium renders WebGL in software (SwiftShader), so viser
    shows it here: the first load gets the console's own words, closing by itself; a reload
    in the same browser gets nothing over the 3D view."""
    from vlmnav_app.web.browser_notes import TITLE, VISER_TITLE

    app = make_app()
    toasts = '[class*="Notification-root"]'
    with headless_chromium() as page:
        logs = []
        page.on("console", lambda message: logs.append(message.text))
        open_console(page, app)
        page.locator(toasts, has_text=TITLE).first.wait_for(timeout=30_000)
        assert any("WebGL support: true" in line and "SwiftShader" in line for line in logs), logs
        assert page.locator(toasts, has_text=VISER_TITLE).count() == 0
        page.locator(toasts, has_text=TITLE).first.wait_for(state="hidden", timeout=30_000)  # closes itself

        logs.clear()
        page.reload()
        open_console(page, app)
        wait_until(lambda: any("WebGL support: true" in line for line in logs), "viser's WebGL check")
        page.wait_for_timeout(500)  # the toast is shown right after that check; the script closes it
        assert page.locator(toasts, has_text=VISER_TITLE).count() == 0
        assert page.locator(toasts, has_text=TITLE).count() == 0


def test_the_goal_box_shows_the_goal_in_force_from_the_start(make_app):
    """Item 12: the box was empty while the episode's goal was "sofa"; a scene change shows
    the new scene's goal."""
    app = make_app(scene="compact_flat")
    goal_box = ("xpath=//label[normalize-space(text())='Goal']"
                "/ancestor::div[contains(@class, 'mantine-Flex-root')][1]//input")
    with headless_chromium() as page:
        open_console(page, app)
        open_tab(page, "Goal")
        assert page.locator(goal_box).input_value() == app.session.goal.text != ""
        other = next(name for name in app.panels.scene.options if name != "compact_flat")
        app.new_episode(scene=other).result()
        idle(app)
        wait_until(lambda: page.locator(goal_box).input_value() == app.session.goal.text, "the new scene's goal")


def test_a_long_recording_path_is_shown_whole_in_its_notification(make_app, tmp_path):
    """Item 9: the Recording notification names where decisions go; a long path wraps instead
    of ending in an ellipsis (viser clips notification text to one line)."""
    deep = tmp_path / ("a_rather_long_folder_name_for_recordings_" * 3) / "session_2026_12_18_class_B"
    app = make_app(record_dir=deep)
    with headless_chromium() as page:
        open_console(page, app)
        app.set_recording(False).result(timeout=60)
        app.set_recording(True).result(timeout=60)
        note = page.locator('[class*="Notification-description"]', has_text="Decisions go to").first
        note.wait_for(timeout=30_000)
        shown = note.evaluate("""(el) => ({
            whole: el.scrollWidth <= el.clientWidth + 1 && el.scrollHeight <= el.clientHeight + 1,
            ellipsis: getComputedStyle(el).textOverflow === 'ellipsis' && getComputedStyle(el).whiteSpace === 'nowrap',
            lines: Math.round(el.getBoundingClientRect().height / parseFloat(getComputedStyle(el).lineHeight)),
        })""")
        assert shown["whole"] and not shown["ellipsis"], shown
        assert shown["lines"] >= 3, shown  # the path itself wraps onto further lines
        assert str(app.session.recorder.directory) in note.inner_text().replace("\n", "")
