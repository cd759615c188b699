"""A Gemini run replays without a key, a network or a model: the run is made against a loopback
Gemini server, the server is stopped, the keys are removed and building any backend fails;
the replay and every export still show the model's stored answers."""

from __future__ import annotations

import pytest

from vlmnav_app.testing.browser import chromium_path, headless_chromium, wait_connected
from vlmnav_app.method import make_agent
from vlmnav_app.method.settings import MethodSettings
from vlmnav_app.replay.app import ReplayApp, replay_server
from vlmnav_app.replay.cli import export_episode
from vlmnav_app.replay.reader import open_run
from vlmnav_app.replay.texts import step_texts
from vlmnav_app.runner import run_episode
from vlmnav_app.scenes.goals import located_goal
from vlmnav_app.vlm.gemini import GeminiBackend, GeminiSettings
from vlmnav_app.vlm.retry import RetryPolicy
from vlmnav_app.testing.fake_vlm import FakeVLMServer, prompt_following

from tests.conftest import wait_until


@pytest.fixture
def gemini_run(tmp_path):
    from vlmnav_app.core.build import build_env, resolve_scene
    from vlmnav_app.core.settings import EpisodeSettings

    scene = resolve_scene("compact_flat")
    env = build_env(scene, EpisodeSettings())
    try:
        with FakeVLMServer(responder=lambda request: prompt_following(request, chatter=True)) as server:
            backend = GeminiBackend(GeminiSettings(base_url=server.url, retry=RetryPolicy(max_attempts=1)),
                                    api_key="test-key-not-kept")
            agent = make_agent("vlmnav", MethodSettings(), backend)
            run_episode(env, agent, backend, located_goal(scene, "bed"), max_steps=3, out_dir=str(tmp_path / "run"),
                        metadata={"scene": scene.name, "method": "vlmnav", "vlm": "gemini"})
    finally:
        env.close()
    return tmp_path / "run"


def no_model(*args, **kwargs):
    raise AssertionError("a replay must not build a model backend")


def test_a_gemini_run_replays_with_no_key_no_server_no_backend(gemini_run, tmp_path, monkeypatch):
    for key in ("GEMINI_API_KEY", "GOOGLE_API_KEY"):
        monkeypatch.delenv(key, raising=False)
    import vlmnav_app.core.build as build
    import vlmnav_app.vlm.registry as registry

    monkeypatch.setattr(build, "build_backend", no_model)
    monkeypatch.setattr(registry, "make_backend", no_model)
    monkeypatch.setattr(GeminiBackend, "__init__", no_model)
    run = open_run(gemini_run)
    episode = run.episodes[0]
    texts = [step_texts(step, episode.backend) for step in episode.steps]
    assert all("Going on." in t.answer and "I see a room." in t.answer for t in texts)  # the stored answers
    for suffix in (".html", ".gif", ".mp4"):
        export_episode(run, episode, tmp_path / f"ep{suffix}")
        assert (tmp_path / f"ep{suffix}").stat().st_size > 1000
    assert "Going on." in (tmp_path / "ep.html").read_text()
    if chromium_path() is None:
        pytest.skip("Debian's chromium is not installed: the browser half is not run")
    app = ReplayApp(run, server=replay_server("127.0.0.1", 0))
    try:
        with headless_chromium() as page:
            page.goto(f"http://127.0.0.1:{app.server.get_port()}")
            wait_connected(page)
            page.get_by_role("tab", name="Prompt and answer").click()
            page.get_by_text("Going on.").first.wait_for(timeout=30_000)
            page.mouse.click(800, 600)
            page.keyboard.press("ArrowRight")
            wait_until(lambda: app.position == 1, "the next step")
    finally:
        app.close()
