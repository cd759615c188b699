"""A whole study: a protocol with two blocks (blind, suggest) and two probes, three simulated
participants in three browser contexts each clicking through to the completion code, then the
report: agreement, Cohen's and Fleiss' kappa and their bootstrap intervals equal a computation
by hand on the same recorded decisions (read here from the files, not through the report)."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.core.recorder import DECISIONS_FILE

from tests.conftest import run_cli, wait_until
from tests.studies.conftest import enter_code_and_start, study_url

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

EPISODE = {"scene": "family_flat", "goal": "sofa", "seed": 3}
PROTOCOL = {
    "title": "End to end", "instructions": "Pick numbers.", "decisions_per_episode": 2,
    "completion_code": "DONE-42",
    "blocks": [{"name": "B1", "condition": "blind", "reveal": True, "episodes": [EPISODE]},
               {"name": "S1", "condition": "suggest", "episodes": [dict(EPISODE, goal="bed", seed=4)]}],
    "probes": [{"scene": "family_flat", "goal": "tv", "seed": 8}, {"scene": "family_flat", "goal": "toilet", "seed": 9}],
}
RESAMPLES = 2000


def policy(name: str, offered: list[int], vlm: int | None) -> int:
    """How each simulated person picks: lowest, highest, or what the VLM chose."""
    if name == "low":
        return min(offered)
    if name == "high":
        return max(offered)
    return vlm if vlm in offered else min(offered)


def run_participant(page, host, code: str, style: str) -> None:
    page.goto(study_url(host))
    wait_connected(page)
    page.get_by_role("button", name="Start the study").wait_for(timeout=60_000)
    participant = next(p for p in host.participants() if not p.code)
    enter_code_and_start(page, participant, code)
    app = participant.app
    while not participant.finished:
        wait_until(lambda: not app.worker.busy and app.session.pending is not None, "the episode")
        session = app.session
        if session.stepper.done:
            before = participant.position
            page.get_by_role("button", name=participant.widgets["next"].label, exact=True).click()
            wait_until(lambda: participant.position == before + 1, "the next episode")
            continue
        wait_until(lambda: session.pending.decision is not None, "the VLM's answer")
        offered = [c.number for c in session.pending.candidates]
        number = policy(style, offered, session.pending.decision.action)
        steps = session.counters.steps
        labels = participant.widgets["choices"].options
        wait_until(lambda: any(label.split(" ")[0] == str(number) for label in participant.widgets["choices"].options),
                   "the choice buttons")
        labels = participant.widgets["choices"].options
        label = next(label for label in labels if label.split(" ")[0] == str(number))
        page.get_by_role("button", name=label, exact=True).click()
        wait_until(lambda: session.counters.steps == steps + 1, f"{code}'s decision")
    page.get_by_text("Your completion code").wait_for(timeout=30_000)
    assert "DONE-42" in page.inner_text("body")


def hand_kappa(pairs):
    n = len(pairs)
    po = sum(1 for h, v in pairs if h == v) / n
    categories = {c for pair in pairs for c in pair}
    pe = sum((sum(1 for h, _ in pairs if h == c) / n) * (sum(1 for _, v in pairs if v == c) / n) for c in categories)
    return (po - pe) / (1 - pe)


def hand_fleiss(subjects):
    shares, total = Counter(), 0
    p_i = []
    for choices in subjects:
        n = len(choices)
        counts = Counter(choices)
        p_i.append(sum(c * (c - 1) for c in counts.values()) / (n * (n - 1)))
        shares.update(counts)
        total += n
    p_bar = sum(p_i) / len(p_i)
    p_e = sum((c / total) ** 2 for c in shares.values())
    return (p_bar - p_e) / (1 - p_e)


def hand_interval(units, statistic):
    rng = np.random.default_rng(0)
    values = []
    for _ in range(RESAMPLES):
        sample = [units[i] for i in rng.integers(0, len(units), size=len(units))]
        try:
            values.append(statistic(sample))
        except ZeroDivisionError:  # undefined on this resample: left out
            pass
    return tuple(float(v) for v in np.percentile(values, [2.5, 97.5]))


def test_three_participants_two_blocks_and_a_report_that_matches_a_hand_computation(make_study, tmp_path):
    host = make_study(PROTOCOL)
    with headless_browser() as browser:
        for code, style in (("P01", "low"), ("P02", "high"), ("P03", "vlm")):
            run_participant(new_page(browser), host, code, style)

    root = host.record_root
    rows = [json.loads(line) for folder in sorted(root.iterdir()) if (folder / DECISIONS_FILE).is_file()
            for line in (folder / DECISIONS_FILE).read_text().splitlines()]
    assert len(rows) == 3 * (2 + 2 + 1 + 1)
    # Counterbalanced: the first and second participants met the blocks in opposite orders.
    orders = {p["code"]: p["order"] for p in (json.loads((f / "participant.json").read_text())
                                               for f in root.iterdir() if (f / "participant.json").is_file())}
    assert orders["P01"] == ["B1", "S1", "probe", "probe"] and orders["P02"] == ["S1", "B1", "probe", "probe"]
    assert orders["P03"] == orders["P01"]  # two blocks: a 2x2 square, the third starts it again
    assert all(r["vlm_visible_before_choice"] == (r["condition"] == "suggest") for r in rows)

    from vlmnav_app.studies.report import load_study, probe_agreement, summarise

    data = load_study(root)
    summary = {(r["scope"], r["condition"]): r for r in summarise(data)}
    blocks = [r for r in rows if r["block"] != "probe"]
    pairs = lambda rs: [(r["human_choice"], r["vlm_choice"]) for r in rs]  # noqa: E731
    by_participant = [[r for r in blocks if r["participant"] == code] for code in ("P01", "P02", "P03")]

    pooled = summary[("pooled", "all")]
    assert pooled["decisions"] == 12
    assert pooled["agreement"] == pytest.approx(sum(h == v for h, v in pairs(blocks)) / 12)
    assert pooled["cohen_kappa"] == pytest.approx(hand_kappa(pairs(blocks)))
    flat_kappa = lambda units: hand_kappa(pairs([r for unit in units for r in unit]))  # noqa: E731
    assert (pooled["cohen_kappa_low"], pooled["cohen_kappa_high"]) == pytest.approx(hand_interval(by_participant, flat_kappa))
    flat_agreement = lambda units: np.mean([h == v for h, v in pairs([r for u in units for r in u])])  # noqa: E731
    assert (pooled["agreement_low"], pooled["agreement_high"]) == pytest.approx(hand_interval(by_participant, flat_agreement))
    angles = [r["angle_difference_deg"] for r in blocks]
    assert pooled["mean_angle_deg"] == pytest.approx(sum(angles) / len(angles))

    for condition in ("blind", "suggest"):
        chosen = [r for r in blocks if r["condition"] == condition]
        assert summary[("pooled", condition)]["cohen_kappa"] == pytest.approx(hand_kappa(pairs(chosen)))
    p3 = summary[("P03", "all")]
    assert p3["agreement"] == 1.0 and p3["cohen_kappa"] == pytest.approx(1.0)

    probes = [[r["human_choice"] for r in rows if r["block"] == "probe" and r["probe"] == n] for n in (0, 1)]
    fleiss = probe_agreement(data)
    assert fleiss.n == 2 and fleiss.value == pytest.approx(hand_fleiss(probes))
    assert (fleiss.low, fleiss.high) == pytest.approx(hand_interval(probes, hand_fleiss))

    result = run_cli("report", str(root), "--csv", str(tmp_path / "d.csv"), "--parquet", str(tmp_path / "d.parquet"))
    assert result.returncode == 0, result.stderr
    assert "Fleiss" in result.stdout and "pooled" in result.stdout
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "d.parquet").num_rows == len(rows)
    summary_table = pq.read_table(tmp_path / "d.summary.parquet").to_pylist()
    assert any(r["scope"] == "probes" and r["fleiss_kappa"] == pytest.approx(fleiss.value) for r in summary_table)
    assert (tmp_path / "d.csv").read_text().count("\n") == len(rows) + 1
