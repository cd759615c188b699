"""A session before load(): what needs its episode says so (EpisodeSession.loaded_stepper /
loaded_scene), instead of an AttributeError on None."""

from __future__ import annotations

import pytest

from vlmnav_app.web.episode_session import EpisodeSession

from tests.console.conftest import console_settings


def test_an_unloaded_session_says_load_first():
    session = EpisodeSession(console_settings())
    assert session.stepper is None and session.scene is None and session.start_pose is None
    for read in (lambda: session.view(), lambda: session.counters, lambda: session.loaded_scene,
                 lambda: session.ask_vlm()):
        with pytest.raises(RuntimeError, match=r"load\(\) the session first"):
            read()
    session.close()  # nothing to close: no error
