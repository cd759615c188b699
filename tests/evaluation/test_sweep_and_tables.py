"""Sweep files, the summary's arithmetic and the paper-shaped tables (no simulator needed)."""

import json

import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.evaluation.plots import plot_sweep
from vlmnav_app.evaluation.summary import summarize
from vlmnav_app.evaluation.sweep import load_sweep, plot_axis
from vlmnav_app.evaluation.tables import details_table, results_table
from vlmnav_app.plugins import backend_display


def subtask(kind, success, spl, steps=10):
    return {"goal_kind": kind, "success": success, "spl": spl, "stopped": bool(success), "steps": steps,
            "final_distance_m": 0.5}


def record(index, subtasks, status="ok", **counts):
    return {"episode_id": f"e{index}", "index": index, "status": status, "subtasks": subtasks,
            "success": sum(s["success"] for s in subtasks) / len(subtasks), "steps": sum(s["steps"] for s in subtasks),
            "wall_time_s": 1.0, **counts}


def test_summary_averages_over_subtasks_and_counts_failures():
    records = [
        record(1, [subtask("object", 1.0, 0.5), subtask("image", 0.0, 0.0), subtask("description", 1.0, 1.0)],
               collisions=3, vlm_calls=60, invalid_answers=6, input_tokens=1000, output_tokens=100, cost_usd=0.01),
        record(0, [subtask("object", 0.0, 0.0, steps=0)], status="error", vlm_calls=0),
    ]
    summary = summarize(records, selected=3)
    assert summary["episodes_selected"] == 3 and summary["episodes_run"] == 2 and summary["episodes_failed"] == 1
    assert summary["sr"] == pytest.approx(0.5) and summary["spl"] == pytest.approx(0.375)
    assert summary["sr_object"] == pytest.approx(0.5) and summary["sr_image"] == 0.0
    assert summary["sr_description"] == 1.0
    assert summary["collisions_per_step"] == pytest.approx(0.1)
    assert summary["invalid_answer_rate"] == pytest.approx(0.1)
    assert summary["vlm_calls_per_step"] == pytest.approx(2.0)
    assert summary["tokens_per_step"] == pytest.approx(1100 / 30)
    assert summary["failed_episodes"][0]["episode_id"] == "e0"
    assert summarize(list(reversed(records)), selected=3) == summary  # order-independent


def test_tables_have_the_papers_columns():
    summary = summarize([record(0, [subtask("object", 1.0, 0.21), subtask("image", 0.0, 0.0)])])
    goat = results_table("goat", [("vlmnav", summary)])
    def cells(line):
        return [c.strip() for c in line.split("|")[1:-1]]

    lines = goat.splitlines()
    assert cells(lines[0]) == ["Method", "Backend", "SR", "SPL", "Image SR", "Object SR", "Description SR"]
    assert cells(lines[2]) == ["vlmnav", "-", "50.0%", "0.105", "0.0%", "100.0%", "-"]  # a summary without a backend
    oracle = {**summary, "backend": backend_display("oracle")}
    gemini = {**summary, "backend": backend_display("gemini", "gemini-flash-latest")}
    objectnav = results_table("objectnav", [("vlmnav", oracle), ("pivot", gemini)])
    assert [cells(line) for line in objectnav.splitlines()[2:]] == [
        ["vlmnav", "oracle (privileged, not a VLM)", "50.0%", "0.105"],
        ["pivot", "gemini (gemini-flash-latest)", "50.0%", "0.105"]]
    details = details_table([("vlmnav", oracle)])
    assert "Collisions/step" in details and "| oracle (privileged, not a VLM) |" in details


def test_every_backend_is_named_and_only_the_privileged_ones_are_marked():
    from vlmnav_app.plugins import BACKENDS

    for name in BACKENDS.names():
        shown = backend_display(name)
        assert shown.startswith(name)
        assert ("privileged" in shown) == BACKENDS.spec(name).privileged
    assert [name for name in BACKENDS.names() if BACKENDS.spec(name).privileged] == ["oracle"]


def test_a_grid_sweep_expands_to_the_product_with_labels(tmp_path):
    path = tmp_path / "sweep.toml"
    path.write_text(
        'name = "methods"\nworkers = 2\n[defaults]\ntask = "objectnav"\nvlm = "oracle"\nepisodes = 4\n'
        '[grid]\nmethod = ["vlmnav", "pivot"]\nslide = [true, false]\n'
        '[[runs]]\nmethod = "vlmnav"\nvlm = "random"\nlabel = "random floor"\n'
    )
    config = load_sweep(path)
    assert [r.label for r in config.runs] == [
        "vlmnav (footprint)", "vlmnav (footprint, no slide)", "pivot", "pivot (no slide)", "random floor"]
    assert config.workers == 2 and all(r.settings.episodes == 4 for r in config.runs)
    assert config.runs[1].settings.episode.allow_slide is False
    assert plot_axis(config) is None


def test_a_sweep_over_a_number_picks_it_as_the_plot_axis(tmp_path):
    path = tmp_path / "fov.json"
    path.write_text(json.dumps({"defaults": {"method": "vlmnav", "vlm": "oracle"}, "grid": {"hfov": [82, 100, 131]}}))
    config = load_sweep(path)
    assert plot_axis(config) == "hfov_deg"
    assert [r.label for r in config.runs] == ["vlmnav (footprint, fov 82)", "vlmnav (footprint, fov 100)", "vlmnav (footprint, fov 131)"]


@pytest.mark.parametrize(
    "text, message",
    [
        ('[grid]\nmethod = ["vlmnav", "magic"]\n', "run 2: --method: expected one of"),
        ('[defaults]\nfov = 90\n[[runs]]\nmethod = "vlmnav"\n', "defaults.fov: unknown setting"),
        ('[grid]\nmethod = []\n', "grid.method: expected a non-empty list"),
        ('name = "x"\n', "no runs"),
        ('[[runs]]\nmethod = "vlmnav"\n[[runs]]\nmethod = "vlmnav"\n', "share the label 'vlmnav (footprint)'"),
        ('[grid\n', "not valid TOML"),
        ('colour = 1\n', "colour: unknown key"),
    ],
)
def test_sweep_file_mistakes_are_one_line(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(UserError) as error:
        load_sweep(path)
    assert message in str(error.value) and str(error.value).startswith(str(path))
    assert "\n" not in str(error.value)


def test_the_plot_is_a_png(tmp_path):
    points = [("vlmnav", x, {"sr": x / 200, "spl": x / 1000}) for x in (82.0, 100.0, 131.0)]
    out = plot_sweep(points, "hfov_deg", tmp_path / "fov.png", title="FOV")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 2000


def test_an_oracle_evals_table_and_summary_say_it_is_privileged_not_a_vlm(tmp_path):
    """`eval --vlm oracle` printed "vlmnav (footprint) | 100.0%", readable as a VLM's result."""
    import json

    from tests.conftest import run_cli

    process = run_cli("eval", "--task", "objectnav", "--method", "vlmnav", "--vlm", "oracle", "--episodes", "1",
                      "--max-steps", "3", "--width", "128", "--height", "72", "--quiet", "--out", str(tmp_path / "run"))
    assert process.returncode == 0, process.stderr[-2000:]
    header, _, row = process.stdout.strip().splitlines()[:3]
    assert [c.strip() for c in header.split("|")[1:3]] == ["Method", "Backend"]
    assert row.split("|")[2].strip() == "oracle (privileged, not a VLM)"
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["backend"] == "oracle (privileged, not a VLM)"
