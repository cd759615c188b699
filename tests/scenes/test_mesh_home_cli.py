"""Mesh homes through the commands a user runs: `scenes validate`, `episodes generate --scenes
X.glb`, `eval --vlm oracle` (SR >= 90 %) and `episode --scene X.glb --up y`; bad input is one
line and exit 2. Fixtures: mesh_home_fixtures.py (trimesh alone)."""

from __future__ import annotations

import json

from tests.conftest import run_cli
from tests.scenes.mesh_home_fixtures import write_hm3d_home, write_plain_home


def test_validate_mesh_homes_and_refuse_bad_ones(tmp_path):
    hm3d = write_hm3d_home(tmp_path / "hm3d", semantic="texture")
    plain = write_plain_home(tmp_path / "plain", fmt="obj")
    result = run_cli("scenes", "validate", str(hm3d), str(plain))
    assert result.returncode == 0, result.stderr
    assert f"OK {hm3d}: 2 rooms, 7 objects in 7 categories" in result.stdout
    assert "7 of 7 objects reachable" in result.stdout
    bad = tmp_path / "broken.glb"
    bad.write_bytes(hm3d.read_bytes()[: len(hm3d.read_bytes()) // 2])
    result = run_cli("scenes", "validate", str(bad))
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "Traceback" not in result.stderr
    assert "truncated" in result.stderr


def test_generate_and_eval_oracle_on_a_mesh_home(tmp_path):
    home = write_hm3d_home(tmp_path / "homes")
    episodes = tmp_path / "eps.json"
    result = run_cli("episodes", "generate", "--task", "objectnav", "--per-scene", "4", "--scenes", str(home),
                     "--out", str(episodes), timeout=300)
    assert result.returncode == 0, result.stderr
    data = json.loads(episodes.read_text())
    assert len(data["episodes"]) == 4 and {e["scene"] for e in data["episodes"]} == {"homes/flat.glb"}
    run = tmp_path / "run"
    result = run_cli("eval", "--episode-file", str(episodes), "--vlm", "oracle", "--method", "vlmnav",
                     "--width", "192", "--height", "108", "--no-replay-images", "--out", str(run), timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads((run / "summary.json").read_text())
    assert summary["episodes_run"] == 4 and summary["episodes_failed"] == 0
    assert summary["sr"] >= 0.9
    assert not any("changed since" in note for note in summary.get("notes", []))


def test_episode_with_up_flag(tmp_path):
    home = write_hm3d_home(tmp_path)
    result = run_cli("episode", "--scene", str(home), "--up", "y", "--goal", "bed", "--vlm", "oracle",
                     "--max-steps", "3", "--width", "128", "--height", "72", "--no-images", "--out", str(tmp_path / "ep"),
                     timeout=300)
    assert result.returncode == 0, result.stderr
    result = run_cli("episode", "--scene", str(home), "--up", "x", "--goal", "bed", "--out", str(tmp_path / "e2"))
    assert result.returncode == 2 and "invalid choice" in result.stderr
