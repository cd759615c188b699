"""The run directory's bookkeeping: partial lines, orphan steps, and a changed configuration."""

import json

import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.evaluation.settings import EvalSettings, fingerprint
from vlmnav_app.evaluation.store import RunDirectory, read_lines


def config_for(settings: EvalSettings) -> dict:
    return {"fingerprint": fingerprint(settings, "digest"), "result_settings": settings.result_settings()}


def test_unfinished_episode_steps_and_a_cut_line_are_dropped_on_reopen(tmp_path):
    config = config_for(EvalSettings())
    run = RunDirectory.open(tmp_path, config)
    run.append_steps([{"episode_id": "a", "step": 0}, {"episode_id": "a", "step": 1}])
    run.append_episode({"episode_id": "a", "success": 1.0})
    run.append_steps([{"episode_id": "b", "step": 0}])  # b never finished
    with run.episodes_path.open("a") as handle:
        handle.write('{"episode_id": "b", "succ')  # killed mid-write
    run.close()  # what the end of the killed process does to its lock

    again = RunDirectory.open(tmp_path, config)
    assert list(again.finished()) == ["a"]
    assert [s["episode_id"] for s in read_lines(again.steps_path)] == ["a", "a"]
    assert again.episodes_path.read_text().endswith("\n")
    again.append_episode({"episode_id": "b", "success": 0.0})
    again.close()
    assert list(RunDirectory.open(tmp_path, config).finished()) == ["a", "b"]


def test_a_different_configuration_is_refused_in_one_line(tmp_path):
    RunDirectory.open(tmp_path, config_for(EvalSettings.of(method="vlmnav"))).close()
    with pytest.raises(UserError) as error:
        RunDirectory.open(tmp_path, config_for(EvalSettings.of(method="wo_nav")))
    message = str(error.value)
    assert "different settings" in message and "method: 'vlmnav' before, 'wo_nav' now" in message
    assert "\n" not in message


def test_a_second_open_of_a_locked_run_is_refused_and_touches_nothing(tmp_path):
    """Within one process too: the lock is per open, not per process."""
    config = config_for(EvalSettings())
    first = RunDirectory.open(tmp_path, config)
    first.append_steps([{"episode_id": "a", "step": 0}])  # a step of an episode in flight
    with pytest.raises(UserError) as error:
        RunDirectory.open(tmp_path, config)
    assert "another eval is running" in str(error.value) and "\n" not in str(error.value)
    assert read_lines(first.steps_path) == [{"episode_id": "a", "step": 0}]  # not dropped as unfinished
    first.close()
    RunDirectory.open(tmp_path, config).close()  # free again once the first run ends


def test_selection_and_workers_do_not_change_the_fingerprint():
    base = EvalSettings()
    assert fingerprint(base, "d") == fingerprint(base.with_(episodes=3, scenes=("x",)), "d")
    assert fingerprint(base, "d") != fingerprint(base.with_(allow_slide=False), "d")
    assert fingerprint(base, "d") != fingerprint(base, "other episode file")
    assert fingerprint(base, "d") == fingerprint(base.with_(max_steps=40), "d")  # the default, spelled out


def test_bad_settings_are_one_line_user_errors():
    for kwargs, text in [
        ({"method": "magic"}, "--method"),
        ({"task": "pointnav"}, "--task"),
        ({"navigability": "sonar"}, "--navigability"),
        ({"success_distance_m": 0.0}, "--success-distance"),
    ]:
        with pytest.raises(UserError, match=text):
            EvalSettings.of(**kwargs)


def test_settings_round_trip_through_json():
    settings = EvalSettings.of(task="goat", allow_slide=False, scenes=("a", "b"), method_overrides={"explore_bias": False})
    assert EvalSettings.from_json(json.loads(json.dumps(settings.to_json()))) == settings


DAMAGED = [b"\xff\xfe\n", b"[1, 2]\n", b"null\n", b"7\n", b'{"episode_id": ["a"]}\n', b'{"episode_id": 3}\n',
           b'{"a": ' + b"[" * 100_000 + b"]" * 100_000 + b"}\n", b'{"episode_id": "c", "n": ' + b"9" * 5000 + b"}\n"]


def test_damaged_lines_in_a_run_directory_are_skipped_on_resume(tmp_path):
    """A run directory copied from elsewhere, or hand-edited: resuming skips what is not a
    record instead of a traceback (UnicodeDecodeError, RecursionError, ValueError, TypeError)."""
    config = config_for(EvalSettings())
    run = RunDirectory.open(tmp_path, config)
    run.append_steps([{"episode_id": "a", "step": 0}])
    run.append_episode({"episode_id": "a", "success": 1.0})
    run.close()
    for path in (run.episodes_path, run.steps_path):
        with path.open("ab") as handle:
            handle.write(b"".join(DAMAGED))
    again = RunDirectory.open(tmp_path, config)
    assert list(again.finished()) == ["a"]
    assert read_lines(again.steps_path) == [{"episode_id": "a", "step": 0}]


@pytest.mark.parametrize("damage", ["directory", "dev_zero"])
def test_a_run_file_that_is_no_file_is_refused_in_one_line(tmp_path, damage):
    config = config_for(EvalSettings())
    RunDirectory.open(tmp_path, config).close()
    steps = tmp_path / "steps.jsonl"
    if damage == "directory":
        steps.mkdir()
    else:
        steps.symlink_to("/dev/zero")
    with pytest.raises(UserError) as error:
        RunDirectory.open(tmp_path, config)
    assert "steps.jsonl" in str(error.value) and "\n" not in str(error.value)


# Fingerprints computed by 2b9d585's EvalSettings, which copied the episode's fields flat: the
# composed settings (an EpisodeSettings inside) must give the same ones, or no run on disk could
# be resumed (its config.json would be refused as "different settings").
STORED_FINGERPRINTS = [
    ({}, "02c60f3c6a52b262"),
    ({"method": "wo_nav"}, "8dd7950c11f07569"),
    ({"task": "goat", "allow_slide": False}, "40fb551f2d0b7d64"),
    ({"vlm": "random", "random_stop_probability": 0.2}, "d9df51ef0bf70c30"),
    ({"vlm": "gemini", "model": "gemini-2.5-flash", "hfov_deg": 100.0, "width": 256, "height": 144, "max_steps": 12,
      "episodes": 3}, "6f91fd3fa2e4bb75"),
    ({"method": "vlmnav", "navigability": "ray", "method_overrides": {"proposer": {"r_max": 1.2}},
      "success_distance_m": 1.2}, "16b5f0c3eda7307f"),
]


@pytest.mark.parametrize("flat, stored", STORED_FINGERPRINTS)
def test_runs_fingerprinted_before_the_settings_were_composed_still_resume(flat, stored):
    settings = EvalSettings.of(**flat)
    assert fingerprint(settings, "d") == stored
    assert settings.episode.max_steps == flat.get("max_steps", 30 if flat.get("task") == "goat" else 40)
