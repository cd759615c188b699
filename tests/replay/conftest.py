"""Real runs of the three kinds, made once per test session: an `episode` run, an `eval` run
(two episodes) and a console recording (auto steps, a human's choice, a teleop move), all with
the real simulator and the offline oracle."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlmnav_app.core.recorder import Recorder
from vlmnav_app.web.episode_session import EpisodeSession
from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings

from tests.console.conftest import console_settings, make_app  # noqa: F401 - make_app is a fixture the tests here use


@pytest.fixture(scope="session")
def episode_run(tmp_path_factory) -> Path:
    from vlmnav_app.core.build import build_episode, resolve_scene
    from vlmnav_app.core.settings import EpisodeSettings
    from vlmnav_app.runner.episode import run_episode
    from vlmnav_app.scenes.goals import located_goal

    out = tmp_path_factory.mktemp("replay") / "episode"
    scene = resolve_scene("compact_flat")
    parts = build_episode(EpisodeSettings(vlm="oracle", max_steps=5), scene, seed=0)
    try:
        run_episode(parts.env, parts.agent, parts.backend, located_goal(scene, "bed"), max_steps=5, out_dir=str(out),
                    metadata={"scene": scene.name, "method": "vlmnav", "vlm": "oracle"})
    finally:
        parts.close()
    return out


@pytest.fixture(scope="session")
def eval_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("replay") / "eval"
    evaluate(EvalSettings.of(vlm="oracle", episodes=2, max_steps=3), out, progress=False, print_table=False)
    return out


@pytest.fixture(scope="session")
def console_run(tmp_path_factory) -> Path:
    """Two auto steps, a human's pick in suggest mode (not the VLM's when it can differ), a teleop move."""
    out = tmp_path_factory.mktemp("replay") / "console"
    session = EpisodeSession(console_settings(), Recorder(out, session_id="S1"))
    session.load()
    try:
        session.auto_step()
        session.auto_step()
        session.set_mode("suggest")
        session.prepare_suggestion()
        offered = [c.number for c in session.pending.candidates]
        other = next((n for n in offered if n != session.pending.vlm_choice), offered[0])
        session.human_choice(other)
        session.teleop("left")
        session.set_mode("auto")
        session.auto_step()
    finally:
        session.close()
    return out
