"""The console's controller API against a real viser server, simulator, agent and oracle."""

from __future__ import annotations

import io
import math
import threading
import time

import numpy as np
import pytest
from PIL import Image

from vlmnav_app.core.recorder import DECISIONS_FILE, read_jsonl
from vlmnav_app.web.uploads import UploadError
from vlmnav_app.errors import UserError

TIMEOUT = 60


def done(future):
    assert future is not None, "the console refused the job (busy)"
    assert future.result(timeout=TIMEOUT) is True, "the job failed (see the notification)"


def png_bytes(height=64, width=96, value=120) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(np.full((height, width, 3), value, np.uint8)).save(buffer, format="PNG")
    return buffer.getvalue()


def test_starts_with_a_scene_a_goal_and_candidates(make_app):
    app = make_app()
    view = app.session.view()
    assert app.server.get_port() > 0
    assert app.session.scene_name and view.goal_label
    assert view.candidates, "the first observation should already offer actions"
    assert view.annotated_image.ndim == 3 and view.annotated_image.shape[2] == 3
    assert app.session.backend_label == "oracle (privileged, not a VLM)"


def test_auto_steps_move_the_agent_and_update_the_view(make_app):
    app = make_app()
    first = app.session.view()
    for _ in range(3):
        done(app.step())
    view = app.session.view()
    assert view.step == 3 and len(view.trajectory) == 4
    assert view.pose != first.pose
    assert not np.array_equal(view.annotated_image, first.annotated_image)
    assert view.answer, "the pipeline panel shows the raw answer of the last call"
    assert "action" in view.prompt.lower()


def test_oracle_reduces_the_distance_to_the_goal(make_app):
    app = make_app()
    start = app.session.view().distance_to_goal
    assert start is not None and start > 0
    for _ in range(4):
        if app.session.counters.done:
            break
        done(app.step())
    assert app.session.view().distance_to_goal < start


def test_concurrent_clicks_run_one_step_at_a_time(make_app):
    app = make_app()
    results = []
    barrier = threading.Barrier(4)

    def click():
        barrier.wait()
        results.append(app.step())

    threads = [threading.Thread(target=click) for _ in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    accepted = [f for f in results if f is not None]
    for future in accepted:
        assert future.result(timeout=TIMEOUT) is True
    assert 1 <= len(accepted) < 4
    assert app.session.counters.steps == len(accepted)
    assert len(app.session.counters.trajectory) == len(accepted) + 1


def test_suggest_mode_override_is_executed_and_recorded(make_app, tmp_path):
    app = make_app(record_dir=tmp_path / "rec")
    done(app.set_mode("suggest"))
    pending = app.session.pending
    assert pending.vlm_choice is not None and app.session.counters.steps == 0, "suggest must not move"
    other = next(c for c in pending.candidates if c.number != pending.vlm_choice)
    pose_before = pending.observation.pose
    done(app.choose(other.number))
    assert app.session.counters.steps == 1
    after = app.session.pending.observation.pose
    heading = math.atan2(after.y - pose_before.y, after.x - pose_before.x)
    if other.r > 0 and math.hypot(after.x - pose_before.x, after.y - pose_before.y) > 0.2:
        expected = pose_before.yaw + other.theta
        assert abs(math.remainder(heading - expected, 2 * math.pi)) < math.radians(25)
    rows, _ = read_jsonl(tmp_path / "rec" / DECISIONS_FILE)
    assert len(rows) == 1
    assert rows[0]["human_choice"] == other.number and rows[0]["vlm_choice"] == pending.vlm_choice
    assert rows[0]["agreed"] is False and rows[0]["mode"] == "suggest"
    for name in rows[0]["images"].values():
        assert (tmp_path / "rec" / name).stat().st_size > 1000
    assert app.session.pending.vlm_choice is not None, "the next suggestion is prepared at once"
    done(app.accept())
    rows, _ = read_jsonl(tmp_path / "rec" / DECISIONS_FILE)
    assert len(rows) == 2 and rows[1]["agreed"] is True
    assert "1/2" in app.session.tally.summary_line()


def test_manual_mode_asks_the_vlm_for_comparison_only(make_app, tmp_path):
    app = make_app(record_dir=tmp_path / "rec", mode="manual")
    assert app.session.view().vlm_choice is None, "manual mode does not show the VLM's choice first"
    with pytest.raises(UserError, match="manual mode"):
        app.step()
    number = app.session.pending.candidates[0].number
    done(app.choose(number))
    rows, _ = read_jsonl(tmp_path / "rec" / DECISIONS_FILE)
    assert len(rows) == 1 and rows[0]["human_choice"] == number and rows[0]["vlm_choice"] is not None


def test_auto_steps_are_not_recorded(make_app, tmp_path):
    app = make_app(record_dir=tmp_path / "rec")
    done(app.step())
    rows, _ = read_jsonl(tmp_path / "rec" / DECISIONS_FILE)
    assert rows == []


def test_choosing_an_action_not_offered_changes_nothing(make_app):
    app = make_app(mode="manual")
    offered = {c.number for c in app.session.pending.candidates}
    missing = next(n for n in range(10) if n not in offered)
    future = app.choose(missing)
    assert future.result(timeout=TIMEOUT) is False
    assert app.session.counters.steps == 0


def test_goal_text_category_and_description(make_app):
    app = make_app()
    scene = app.session.scene
    category = scene.objects[-1].category
    done(app.set_goal_text(f"  {category.upper()} "))
    assert app.session.goal.kind == "object" and app.session.goal.category == category
    target = scene.objects[0]
    done(app.set_goal_text(target.description))
    assert app.session.goal.kind == "description" and app.session.goal.instance_id == target.id
    with pytest.raises(UserError):
        app.set_goal_text("   ")


def test_upload_bad_files_change_nothing_and_good_ones_set_an_image_goal(make_app):
    app = make_app()
    goal_before = app.session.goal
    with pytest.raises(UploadError):  # refused before any job: nothing to decode
        app.upload_goal(b"")
    for content in (b"not an image", b"GIF89a" + bytes(100)):  # refused by the decoding job
        future = app.upload_goal(content)
        assert future is not None and future.result(timeout=TIMEOUT) is False
    assert app.session.goal is goal_before and app.session.counters.steps == 0
    done(app.upload_goal(png_bytes()))
    goal = app.session.goal
    assert goal.kind == "image" and goal.image.shape == (64, 96, 3)
    assert app.panels.goal_image.visible


def test_run_and_pause(make_app):
    app = make_app()
    app.panels.rate.value = 5.0
    app.run()
    assert app.panels.step.disabled and app.panels.run.label == "Pause"
    deadline = time.monotonic() + TIMEOUT
    while app.session.counters.steps < 2 and time.monotonic() < deadline and not app.session.counters.done:
        time.sleep(0.05)
    app.pause()
    time.sleep(0.6)  # the step in flight finishes
    steps = app.session.counters.steps
    assert steps >= 2 or app.session.counters.done
    time.sleep(0.6)
    assert app.session.counters.steps == steps, "paused: no more steps"
    assert not app.running and not app.panels.step.disabled and app.panels.run.label == "Run"


def test_stop_here_ends_the_episode_and_new_episode_restarts(make_app):
    app = make_app()
    done(app.stop_here())
    view = app.session.view()
    assert view.status == "stopped" and view.success is False and not view.candidates
    assert app.step().result(timeout=TIMEOUT) is False, "no steps after the end"
    done(app.new_episode())
    assert app.session.counters.steps == 0 and app.session.view().candidates


def test_reset_returns_to_the_start(make_app):
    app = make_app()
    start = app.session.view().pose
    done(app.step())
    done(app.teleop("left"))
    assert app.session.view().pose != start
    done(app.reset())
    assert app.session.view().pose == pytest.approx(start)
    assert app.session.counters.steps == 0


def test_teleop_moves_without_a_decision(make_app):
    app = make_app()
    before = app.session.view().pose
    done(app.teleop("left"))
    after = app.session.view().pose
    assert math.remainder(after[2] - before[2], 2 * math.pi) == pytest.approx(math.radians(15), abs=1e-6)
    done(app.teleop("forward"))
    moved = app.session.view().pose
    assert math.hypot(moved[0] - after[0], moved[1] - after[1]) <= 0.25 + 1e-6


def test_a_taken_port_is_refused_with_a_clear_message(make_app):
    from vlmnav_app.console.serve import serve_forever
    from vlmnav_app.web.serve_settings import console_settings

    app = make_app()
    with pytest.raises(UserError, match="already in use"):
        serve_forever(console_settings(port=app.server.get_port(), vlm="oracle"))


def test_example_goal_image_is_located_and_revealed(make_app):
    from vlmnav_app.console.goals import example_goals

    app = make_app()
    example = example_goals()[0]
    done(app.use_example_goal(example.name))
    goal = app.session.goal
    assert goal.kind == "image" and goal.instance_id == example.instance_id and goal.image.ndim == 3
    assert app.session.scene_name == example.scene
    assert app.session.view().distance_to_goal is not None, "an example goal is located: distance known"
    app.set_reveal_goal(True)
    assert len(app.scene_view._goal_nodes) == 2  # one box and one label for the single instance
    app.set_reveal_goal(False)
    assert app.scene_view._goal_nodes == []


def test_every_method_steps_in_suggest_mode(make_app):
    app = make_app(mode="suggest")
    for method in ("wo_nav", "prompt_only", "pivot"):
        done(app.new_episode(method=method))
        assert app.session.agent.name == method
        pending = app.session.pending
        assert pending.decision is not None, f"{method}: suggest mode asks the VLM at once"
        done(app.accept())
        assert app.session.counters.steps == 1
    view = app.session.view()
    assert view.vlm_action is not None or view.vlm_choice in (None, -1)


def test_recording_toggle_starts_a_recorder(make_app, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    app = make_app(mode="suggest")
    for outside in ("/etc/vlmnav", "../elsewhere"):
        app.panels.record_dir.value = outside
        with pytest.raises(UserError, match="must be inside"):
            app.set_recording(True)
    assert app.session.recorder is None
    app.panels.record_dir.value = "from-ui"
    done(app.set_recording(True))
    done(app.accept())
    rows, _ = read_jsonl(tmp_path / "from-ui" / DECISIONS_FILE)
    assert len(rows) == 1 and rows[0]["human_choice"] == rows[0]["vlm_choice"]
    done(app.set_recording(False))
    done(app.accept())
    rows, _ = read_jsonl(tmp_path / "from-ui" / DECISIONS_FILE)
    assert len(rows) == 1, "recording off: nothing more is written"


def test_gemini_is_the_default_with_a_key_and_the_key_never_reaches_the_page(make_app, monkeypatch):
    from vlmnav_app.testing.fake_vlm import FakeVLMServer, Reply

    key = "AIza-test-key-must-not-leak-123"
    monkeypatch.setenv("GEMINI_API_KEY", key)
    with FakeVLMServer(responder=lambda request: Reply(text="I see a hallway. {'action': 1}")) as fake:
        app = make_app(vlm=None, base_url=fake.url, mode="suggest")
        assert app.session.backend_name == "gemini"
        assert "gemini" in app.session.backend_label and "oracle" not in app.session.backend_label
        view = app.session.view()
        assert view.vlm_choice == 1 and "hallway" in view.answer
        assert view.tokens is not None and view.tokens[0] > 0
        done(app.accept())
        texts = [view.prompt, view.answer, view.parsed, app.panels.status.content, app.panels.answer.content,
                 app.panels.prompt.content, app.panels.pipeline_facts.content, app.panels.backend_note.content]
        assert all(key not in text for text in texts)
        assert fake.requests and all(key not in request.path for request in fake.requests)


def test_an_upload_while_a_job_runs_waits_for_it_instead_of_being_lost(make_app, tmp_path):
    """A goal image that arrives while the worker is busy (a step, or the previous upload's
    error still being published) is decoded after it, not refused: the browser does not send a
    chosen file again, so a refusal would lose it."""
    import threading

    from tests.console.test_browser import png_file

    app = make_app()
    release = threading.Event()
    busy = app.worker.try_submit(lambda: release.wait(30))
    assert busy is not None and app.worker.busy
    future = app.upload_goal(png_file(tmp_path / "goal.png").read_bytes())
    assert future is not None, "the upload was refused as busy"
    assert app.session.goal.kind != "image"  # not before the running job ends
    release.set()
    assert future.result(timeout=60) is True
    assert app.session.goal.kind == "image"


def test_the_sidebar_images_go_out_before_the_pipeline_tabs(make_app):
    """A step's annotated view and map are sent in a batch of their own, and the Pipeline
    tab (its stage images, made then (session.LazyImages), its facts, prompt and answer) is
    drawn and sent only after the pause that lets the browser paint the first batch (not while
    viser's event loop is still sending it, nor in it for the browser to lay out first)."""
    app = make_app()
    events = []
    server, panels = app.server, app.panels
    names = {id(getattr(panels, name)): name
             for name in ("annotated", "map", "pipeline", "status", "pipeline_facts", "prompt", "answer")}
    image_type, text_type = type(panels.annotated), type(panels.prompt)
    image, content = image_type.image, text_type.content

    def recording(prop):
        def record(self, value):
            if id(self) in names:
                events.append(names[id(self)])
            prop.fset(self, value)
        return property(prop.fget, record)

    real_flush, real_draw, real_pause = server.flush, panels.draw_pipeline, app._let_the_browser_paint
    image_type.image, text_type.content = recording(image), recording(content)
    try:
        server.flush = lambda: (events.append("flush"), real_flush())[1]
        app._let_the_browser_paint = lambda: (events.append("pause"), real_pause())[1]
        panels.draw_pipeline = lambda view: (events.append("made" if view.pipeline_images._images is None else "early"),
                                             real_draw(view))[1]
        events.clear()
        app.step().result()
    finally:
        image_type.image, text_type.content = image, content
    first_flush = events.index("flush")
    pipeline_tab = {"pipeline", "pipeline_facts", "prompt", "answer"}
    assert {"annotated", "map", "status"} <= set(events[:first_flush]) and not pipeline_tab & set(events[:first_flush])
    second_flush = events.index("flush", first_flush + 1)
    assert events[first_flush + 1:first_flush + 3] == ["pause", "made"]
    assert set(events[first_flush + 3:second_flush]) == pipeline_tab
