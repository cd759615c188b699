"""`vlmnav-app perf sim` end to end (tiny resolution, one pose)."""

from __future__ import annotations

from vlmnav_app.cli import main


def test_perf_sim_prints_a_row_per_resolution(capsys):
    assert main(["perf", "sim", "--repeats", "1", "--scene", "studio_plus", "--resolutions", "64x36,80x45"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.strip().startswith(("64x36", "80x45"))]
    assert len(rows) == 2
    for row in rows:
        values = [float(v) for v in row.split()[1:]]
        assert len(values) == 5 and all(v >= 0 for v in values)


def test_perf_sim_bad_input_is_a_one_line_error(capsys):
    assert main(["perf", "sim", "--resolutions", "64by36"]) == 2
    assert "WIDTHxHEIGHT" in capsys.readouterr().err
    assert main(["perf", "sim", "--scene", "no_such_scene"]) == 2
    assert "no_such_scene" in capsys.readouterr().err
