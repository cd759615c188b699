"""Shared fixtures: a real console (viser server on a free port, real simulator, real agent,
the offline oracle) per test module."""

from __future__ import annotations

from pathlib import Path

import pytest

from vlmnav_app.web import serve_settings as console_settings_module
from vlmnav_app.web.serve_settings import ConsoleSettings

TEST_OUTPUT = Path(__file__).resolve().parents[2] / "test-output" / "console"


def console_settings(**overrides) -> ConsoleSettings:
    values = dict(port=0, vlm="oracle", mode="auto", seed=5)
    values.update(overrides)
    return console_settings_module.console_settings(**values)


@pytest.fixture
def make_app():
    """Build ConsoleApps on free ports; all are closed at the end of the test."""
    from vlmnav_app.console.app import ConsoleApp
    from vlmnav_app.web.server_pieces import quiet_server

    apps = []

    def build(**overrides):
        settings = console_settings(**overrides)
        app = ConsoleApp(settings, server=quiet_server("127.0.0.1", 0))
        apps.append(app)
        return app

    yield build
    for app in apps:
        app.close()


@pytest.fixture
def output_dir() -> Path:
    TEST_OUTPUT.mkdir(parents=True, exist_ok=True)
    return TEST_OUTPUT
