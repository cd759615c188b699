import json

import pytest

from vlmnav_app.cli import main
from vlmnav_app.runner.records import read_steps


def test_episode_command_runs_and_records(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("GEMINI_API_KEY", raising=False)
    monkeypatch.delenv("GOOGLE_API_KEY", raising=False)  # default backend: the oracle
    out = tmp_path / "run"
    code = main(["episode", "--scene", "compact_flat", "--goal", "plant", "--max-steps", "12", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["success"] is True and summary["backend"] == "oracle (privileged, not a VLM)"
    assert "VLM oracle (privileged, not a VLM)" in captured.err and "step   0:" in captured.err
    assert len(read_steps(out / "steps.jsonl")) == summary["steps"]
    assert json.loads((out / "run.json").read_text())["method"] == "vlmnav"
    assert len(list(out.glob("images/*_annotated.jpg"))) == summary["steps"]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--scene", "no_such_flat", "--goal", "sofa"], "unknown scene 'no_such_flat'"),
        (["--scene", "compact_flat", "--goal", "desk"], "has no desk"),
        (["--scene", "compact_flat", "--goal", "a spaceship"], "no object in scene"),
        (["--scene", "compact_flat", "--goal", "sofa", "--vlm", "gemini"], "GEMINI_API_KEY"),
        (["--scene", "compact_flat", "--goal", "sofa", "--max-steps", "0"], "--max-steps"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch, extra, words):
    monkeypatch.delenv("GEMINI_API_KEY", raising=False)
    monkeypatch.delenv("GOOGLE_API_KEY", raising=False)
    code = main(["episode", *extra, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and words in err and len(err.splitlines()) == 1 and err.startswith("error:")


def test_an_existing_run_is_not_overwritten(tmp_path, capsys):
    (tmp_path / "steps.jsonl").write_text('{"type": "step"}\n')
    code = main(["episode", "--scene", "compact_flat", "--goal", "plant", "--vlm", "oracle", "--out", str(tmp_path)])
    assert code == 2 and "already exists" in capsys.readouterr().err
    assert (tmp_path / "steps.jsonl").read_text() == '{"type": "step"}\n'


def test_gemini_through_a_base_url(tmp_path, capsys, monkeypatch, fake_vlm):
    monkeypatch.setenv("GEMINI_API_KEY", "test-key-Zq8SECRET16180")
    out = tmp_path / "run"
    code = main(["episode", "--scene", "compact_flat", "--goal", "the blue chair", "--vlm", "gemini",
                 "--model", "gemini-3.8-flash", "--base-url", fake_vlm.url, "--max-steps", "2", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert {request.model for request in fake_vlm.requests} == {"gemini-3.8-flash"} and len(fake_vlm.requests) == 4
    summary = json.loads(captured.out.strip().splitlines()[-1])
    assert summary["vlm_calls"] == 4 and summary["image_bytes"] > 0 and summary["model"] == "fake-vlm-001"
    assert json.loads((out / "run.json").read_text())["goal"] == {"kind": "description", "text": "the blue chair", "category": "chair", "instance_id": "chair_2"}
    for text in (captured.out, captured.err, (out / "steps.jsonl").read_text()):
        assert "test-key-Zq8SECRET16180" not in text
