"""Every registered method, backend and navigability mode is offered by every CLI (`episode`,
`eval`, `serve`, `perf-method`; `sweep` files are checked against the same registry) and by the
console's dropdowns (a real viser server); registering one more method is all it takes."""

import argparse

import pytest

from vlmnav_app.cli import build_parser
from vlmnav_app.testing.console import console_app
from vlmnav_app.errors import UserError
from vlmnav_app.plugins import BACKENDS, METHODS, NAVIGABILITY_MODES, PluginSpec

# (command, flag, registry): every flag that names a plugin
OFFERS = [
    ("episode", "--method", METHODS), ("episode", "--vlm", BACKENDS), ("episode", "--navigability", NAVIGABILITY_MODES),
    ("eval", "--method", METHODS), ("eval", "--vlm", BACKENDS), ("eval", "--navigability", NAVIGABILITY_MODES),
    ("serve", "--method", METHODS), ("serve", "--vlm", BACKENDS), ("serve", "--navigability", NAVIGABILITY_MODES),
    ("perf-method", "--method", METHODS), ("perf-method", "--mode", NAVIGABILITY_MODES),
]


def subcommand(name: str) -> argparse.ArgumentParser:
    parser = build_parser()
    return parser._subparsers._group_actions[0].choices[name]


def choices(command: str, flag: str) -> tuple:
    action = next(a for a in subcommand(command)._actions if flag in a.option_strings)
    return tuple(action.choices)


@pytest.mark.parametrize("command, flag, registry", OFFERS)
def test_every_cli_offers_every_registered_name(command, flag, registry):
    assert choices(command, flag) == registry.names()
    help_text = subcommand(command).format_help()
    assert all(name in help_text for name in registry.names())


def test_the_console_dropdowns_offer_every_method_and_backend():
    with console_app() as app:
        assert tuple(app.panels.method.options) == METHODS.names()
        assert sorted(app.panels.backend.options) == sorted(BACKENDS.names())


def write_sweep(tmp_path, methods, backends):
    path = tmp_path / "sweep.toml"
    quoted = lambda names: ", ".join(f'"{n}"' for n in names)  # noqa: E731
    path.write_text(f'name = "all"\n[grid]\nmethod = [{quoted(methods)}]\nvlm = [{quoted(backends)}]\n')
    return path


def test_a_sweep_accepts_every_registered_method_and_backend_and_nothing_else(tmp_path):
    from vlmnav_app.evaluation.sweep import load_sweep

    config = load_sweep(write_sweep(tmp_path, METHODS.names(), BACKENDS.names()))
    pairs = {(run.settings.method, run.settings.vlm) for run in config.runs}
    assert pairs == {(m, b) for m in METHODS.names() for b in BACKENDS.names()}
    with pytest.raises(UserError, match="choose one of|expected one of"):
        load_sweep(write_sweep(tmp_path, ["no_such_method"], ["oracle"]))


@pytest.fixture
def probe_method(monkeypatch):
    """One registration of a new method (here VLMnav's agent under another name)."""
    monkeypatch.setitem(METHODS._specs, "probe", PluginSpec("probe", "vlmnav_app.method.agents.vlmnav:VLMnavAgent"))
    return "probe"


def test_one_registration_offers_a_new_method_everywhere(probe_method, tmp_path):
    from vlmnav_app.core.build import build_episode
    from vlmnav_app.core.settings import EpisodeSettings
    from vlmnav_app.evaluation.settings import EvalSettings

    for command, flag, registry in OFFERS:
        if registry is METHODS:
            assert probe_method in choices(command, flag), (command, flag)
    assert EvalSettings.of(method=probe_method).episode.method == probe_method
    parts = build_episode(EpisodeSettings(method=probe_method, vlm="oracle"), "compact_flat")
    try:
        assert type(parts.agent).__name__ == "VLMnavAgent"
    finally:
        parts.close()
    with console_app() as app:
        assert probe_method in app.panels.method.options


def test_an_unregistered_name_is_one_clear_line():
    from vlmnav_app.core.settings import EpisodeSettings

    with pytest.raises(UserError, match=r"--method: expected one of vlmnav, wo_nav, prompt_only, pivot, got 'nope'"):
        EpisodeSettings(method="nope")
    with pytest.raises(UserError, match="unknown VLM backend 'nope'; choose one of: gemini, openai, oracle, random"):
        BACKENDS.spec("nope")
