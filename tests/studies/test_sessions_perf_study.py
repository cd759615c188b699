"""`vlmnav-app sessions-perf --study FILE`: study pages under load (issue 27). Two raw websocket
participants on `serve --study studies/capacity.toml`, each with its own server-issued cookie and
code, choose for a few seconds; the report has both participants' clicks timed, nothing missed,
no error. No timing is asserted (timings never gate tests: docs/BENCHMARKS.md)."""

from __future__ import annotations

import json
from pathlib import Path

from vlmnav_app.cli import main

PROTOCOL = Path(__file__).resolve().parents[2] / "studies" / "capacity.toml"


def test_study_pages_report_every_participants_clicks(tmp_path, capsys):
    report = tmp_path / "perf.json"
    code = main(["sessions-perf", "--study", str(PROTOCOL), "--participants", "2", "--period", "1.5",
                 "--duration", "6", "--json", str(report)])
    assert code == 0
    [round_] = json.loads(report.read_text())
    assert round_["mode"] == "study" and round_["participants"] == 2
    assert len(round_["steps_per_participant"]) == 2 and all(n > 0 for n in round_["steps_per_participant"])
    assert round_["steps"] == sum(round_["steps_per_participant"])
    assert round_["p50_ms"] > 0 and round_["p90_ms"] > 0
    assert round_["missed"] == 0 and round_["idle"] == 0 and round_["errors"] == []
    assert round_["per_session_mb"] is not None and round_["rss_mb"] > round_["rss_idle_mb"]
    assert "2 participants:" in capsys.readouterr().out
