"""Yes/no flags take their sense and default from the setting they set (core/cli_args.add_switch):
every front end's parser, with nothing given, gives the setting's own default; the flag gives its
opposite; `episode` and `eval` spell the replay images' flag the same way."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from vlmnav_app.core.cli_args import add_switch
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.defaults import REPLAY_IMAGES
from vlmnav_app.cli import build_parser
from vlmnav_app.evaluation.cli import _settings_from_args
from vlmnav_app.evaluation.settings import EvalSettings

EPISODE = ["episode", "--scene", "compact_flat", "--goal", "sofa", "--out", "/tmp/unused"]
EVAL = ["eval", "--method", "vlmnav", "--vlm", "oracle", "--out", "/tmp/unused"]


def parse(argv: list[str]) -> argparse.Namespace:
    return build_parser().parse_args(argv)


@pytest.mark.parametrize("argv", [EPISODE, EVAL], ids=["episode", "eval"])
def test_nothing_given_is_each_settings_default(argv):
    args = parse(argv)
    assert args.allow_slide is EpisodeSettings().allow_slide
    assert args.replay_images is EvalSettings().replay_images is REPLAY_IMAGES


@pytest.mark.parametrize("argv", [EPISODE, EVAL], ids=["episode", "eval"])
def test_each_flag_turns_its_setting_the_other_way(argv):
    args = parse([*argv, "--no-slide", "--no-replay-images"])
    assert args.allow_slide is (not EpisodeSettings().allow_slide)
    assert args.replay_images is (not REPLAY_IMAGES)


def test_episode_still_takes_its_older_spelling():
    assert parse([*EPISODE, "--no-images"]).replay_images is False


def test_the_eval_settings_get_the_flag():
    assert _settings_from_args(parse([*EVAL, "--no-replay-images"])).replay_images is False
    assert _settings_from_args(parse(EVAL)).replay_images is True


@pytest.mark.parametrize("default", [True, False])
def test_the_flag_follows_the_default_it_is_given(default):
    parser = argparse.ArgumentParser()
    add_switch(parser, "thing", default, "the thing")
    flag = "--no-thing" if default else "--thing"
    assert parser.parse_args([]).thing is default
    assert parser.parse_args([flag]).thing is (not default)
    with pytest.raises(SystemExit):
        parser.parse_args(["--thing" if default else "--no-thing"])
    assert ("on by default" if default else "off by default") in parser.format_help()


def test_every_yes_no_episode_setting_has_its_flag():
    # a bool setting added to EpisodeSettings without a flag shows up here
    booleans = [f.name for f in dataclasses.fields(EpisodeSettings) if f.type in ("bool", bool)]
    args = vars(parse(EPISODE))
    assert booleans and all(name in args for name in booleans)
