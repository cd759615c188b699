"""The study report's tables: episodes numbered from 1 per participant, ISO 8601 times, intervals
with their caveats, Krippendorff's alpha beside Fleiss' kappa, and intra-rater agreement when the
protocol repeats its probes. The directories are written by the console's own Recorder, the
figures checked against scikit-learn, statsmodels and the krippendorff package."""

from __future__ import annotations

import csv
import json
from datetime import datetime

import krippendorff
import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score
from statsmodels.stats.inter_rater import aggregate_raters, fleiss_kappa

from vlmnav_app.core.recorder import Recorder
from vlmnav_app.studies.cli import report_study
from vlmnav_app.studies.protocol import parse_protocol
from vlmnav_app.studies.report import decision_table, format_report, load_study, probe_figures, summarise
from vlmnav_app.studies.stats import BootstrapSettings

BLOCK = {"name": "A", "condition": "blind", "episodes": [{"scene": "compact_flat", "goal": "bed"}]}
FAST = BootstrapSettings(resamples=300)
PROBES = [{"scene": "compact_flat", "goal": "bed", "seed": s} for s in range(3)]


def write_participant(root, number: int, code: str, rows: list[dict]) -> None:
    """`rows`: (recorded episode, fields) as a study session records them."""
    recorder = Recorder(root / f"p{number:03d}-{code}", session_id=f"S{number}")
    for step, row in enumerate(rows):
        episode = row.pop("_episode")
        recorder.record_decision({"participant": code, "participant_number": number, "condition": "blind",
                                  "vlm_visible_before_choice": False, "goal": {"text": "bed"}, "scene": "s",
                                  **row}, episode=episode, step=step, images={})
    (root / f"p{number:03d}-{code}" / "participant.json").write_text(json.dumps({"code": code, "number": number}))


def block_row(episode: int, human: int, vlm: int, time: float = 1766372888.25) -> dict:
    return {"_episode": episode, "block": "A", "item": episode - 2, "probe": None, "human_choice": human,
            "vlm_choice": vlm, "angle_difference_deg": 0.0 if human == vlm else 30.0, "time": time}


def probe_row(probe: int, human: int, episode: int) -> dict:
    return {"_episode": episode, "block": "probe", "item": 10 + probe, "probe": probe, "human_choice": human,
            "vlm_choice": 1, "angle_difference_deg": None, "time": 1766372900.0}


@pytest.fixture
def study(tmp_path):
    root = tmp_path / "study"
    root.mkdir()
    (root / "study.json").write_text(json.dumps({"title": "t", "probes": 3, "repeat_probes": True}))
    # the console's episode counter starts at 2 for a participant (the session loaded its
    # first scene before the code was entered): the report numbers from 1
    write_participant(root, 1, "P1", [block_row(2, 1, 1), block_row(2, 2, 1), block_row(3, 3, 3),
                                      probe_row(0, 1, 4), probe_row(1, 2, 5), probe_row(2, 3, 6),
                                      probe_row(0, 1, 7), probe_row(1, 3, 8), probe_row(2, 3, 9)])
    write_participant(root, 2, "P2", [block_row(2, 0, 1), block_row(3, 2, 2),
                                      probe_row(0, 1, 4), probe_row(1, 2, 5), probe_row(2, 2, 6),
                                      probe_row(0, 2, 7), probe_row(1, 2, 8), probe_row(2, 2, 9)])
    write_participant(root, 3, "P3", [block_row(2, 1, 1), probe_row(0, 2, 4), probe_row(1, 2, 5), probe_row(2, 1, 6)])
    return root


def test_episodes_are_numbered_from_1_per_participant_and_times_are_iso_8601(study):
    table = decision_table(load_study(study))
    by_code = {}
    for row in table:
        by_code.setdefault(row["participant"], []).append(row["episode"])
    assert by_code["P1"] == [1, 1, 2, 3, 4, 5, 6, 7, 8] and by_code["P2"] == [1, 2, 3, 4, 5, 6, 7, 8]
    assert by_code["P3"][0] == 1
    assert table[0]["time"] == "2025-12-22T03:08:08.250+00:00"
    assert datetime.fromisoformat(table[0]["time"]).timestamp() == 1766372888.25


def test_probe_figures_equal_statsmodels_krippendorff_and_scikit_learn(study):
    data = load_study(study)
    figures = probe_figures(data)
    first = [[1, 1, 2], [2, 2, 2], [3, 2, 1]]  # probe x participant, first answers
    table, _ = aggregate_raters(np.array(first))
    assert figures.fleiss.value == pytest.approx(fleiss_kappa(table))
    alpha = krippendorff.alpha(reliability_data=np.array(first).T, level_of_measurement="nominal")
    assert figures.alpha.value == pytest.approx(alpha)
    # intra-rater: P1 and P2 answered every probe twice; P3 once (left out)
    firsts, seconds = [1, 2, 3, 1, 2, 2], [1, 3, 3, 2, 2, 2]
    assert figures.repeats == 6 and figures.intra_agreement.n == 2
    assert figures.intra_agreement.value == pytest.approx(np.mean(np.equal(firsts, seconds)))
    assert figures.intra_kappa.value == pytest.approx(cohen_kappa_score(firsts, seconds))


def test_the_report_says_what_weakens_each_interval(study):
    data = load_study(study)
    rows = summarise(data, FAST)
    text = format_report(data, rows, probe_figures(data, FAST))
    assert "Krippendorff's alpha (nominal)" in text and "intra-rater" in text
    assert "! caveats" in text
    assert "pooled/all agreement: n=3 < 10: interval too narrow to trust" in text
    assert "probes krippendorff_alpha: n=3 < 10" in text and "probes fleiss_kappa: n=3 < 10" in text
    pooled = next(r for r in rows if r["scope"] == "pooled" and r["condition"] == "all")
    assert pooled["cohen_kappa_n"] == 3 and "n=3 < 10" in pooled["cohen_kappa_flags"]
    # P3's single decision: no interval, and it says so
    single = next(r for r in rows if r["scope"] == "P3" and r["condition"] == "all")
    assert single["agreement_low"] is None and single["agreement_flags"] == "n=1: no interval"


def test_the_csv_files_carry_iso_times_caveats_and_the_probe_rows(study, tmp_path, capsys):
    assert report_study(study, csv_path=tmp_path / "d.csv") == 0
    with open(tmp_path / "d.csv", newline="") as handle:
        decisions = list(csv.DictReader(handle))
    assert decisions[0]["time"].endswith("+00:00") and decisions[0]["episode"] == "1"
    with open(tmp_path / "d.summary.csv", newline="") as handle:
        summary = {r["scope"]: r for r in csv.DictReader(handle)}
    assert summary["probes"]["krippendorff_alpha"] and summary["probes"]["fleiss_kappa_flags"].startswith("n=3")
    assert summary["probes-repeated"]["intra_kappa"] and summary["probes-repeated"]["decisions"] == "6"


def test_repeat_probes_shows_every_probe_a_second_time_after_all_of_them():
    protocol = parse_protocol({"blocks": [BLOCK], "probes": PROBES, "repeat_probes": True})
    probes = [(item.probe, item.repeat) for item in protocol.items_for(0) if item.kind == "probe"]
    assert probes == [(0, 0), (1, 0), (2, 0), (0, 1), (1, 1), (2, 1)]
    assert protocol.to_json()["repeat_probes"] is True
    once = parse_protocol({"blocks": [BLOCK], "probes": PROBES})
    assert [item.probe for item in once.items_for(0) if item.kind == "probe"] == [0, 1, 2]
