"""Human baseline blocks (issue 27, `kind = "episode"`): a study of one episode block over two
bundled ObjectNav episodes (eval's own episode file), three participants in three browser
contexts driving whole episodes through the candidate numbers and Stop here; one is cut off
mid-episode by a server restart and resumes at the same step with the same code and cookie;
a fourth browser typing a code in use is refused in one line. Then the report: human SR / SPL
equal a computation by hand from the recorded step lines, and `--against` an eval run made here
gives the paired difference on the episode ids both have, equal to a hand computation."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from vlmnav_app.testing.browser import chromium_path, headless_browser, new_page, wait_connected
from vlmnav_app.core.recorder import EPISODES_FILE, STEPS_FILE

from tests.conftest import run_cli, wait_until
from tests.studies.conftest import enter_code_and_start, study_url

pytestmark = [
    pytest.mark.browser,
    pytest.mark.slow,
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed (apt-get install -y chromium)"),
]

IDS = ["compact_flat-000", "compact_flat-001"]  # one scene: no scene to load between them
MAX_STEPS = 8
PROTOCOL = {
    "title": "Drive there", "instructions": "Drive to the goal, then press Stop here.",
    "completion_code": "BASE-1",
    "blocks": [{"name": "H", "kind": "episode", "episode_file": "episodes/objectnav_v1.json",
                "episode_ids": IDS, "max_steps": MAX_STEPS}],
}
STOP_LABEL = "Stop here (I am at the goal)"


def greedy(session) -> int:
    """The number whose collision-checked move ends nearest the goal (what the oracle values)."""
    stepper = session.stepper
    pose = stepper.pose

    def after(c):
        moved = session.env.dry_run_move(pose, c.theta, c.r).pose
        return (round(float(stepper.field.distance(moved.x, moved.y)), 4), c.number)

    return min(session.pending.candidates, key=after).number


def wait_idle(participant) -> None:
    app = participant.app
    wait_until(lambda: not app.worker.busy and app.session.pending is not None, "the page to settle")


def click_number(page, participant, number: int) -> None:
    session = participant.app.session
    steps = session.counters.steps
    wait_until(lambda: str(number) in participant.widgets["choices"].options, "the choice buttons")
    page.get_by_role("button", name=str(number), exact=True).click()
    wait_until(lambda: session.counters.steps == steps + 1, "the step")


def click_stop(page, participant) -> None:
    session = participant.app.session
    page.get_by_role("button", name=STOP_LABEL).click()
    wait_until(lambda: session.stepper.done, "the stop")


def drive(page, participant, style: str, until_steps: int | None = None) -> None:
    """Drive the current episode: "greedy" (stop inside the region), "early" (stop after 2
    steps); `until_steps`: leave the episode running after that many steps."""
    session = participant.app.session
    while True:
        wait_idle(participant)
        if session.stepper.done or (until_steps is not None and session.stepper.steps >= until_steps):
            return
        assert session.pending.decision is None  # the model is never asked in an episode block
        if (style == "greedy" and session.stepper.in_region()) or (style == "early" and session.stepper.steps >= 2):
            click_stop(page, participant)
        else:
            click_number(page, participant, greedy(session))


def next_episode(page, participant) -> None:
    before = participant.position
    page.get_by_role("button", name=participant.widgets["next"].label, exact=True).click()
    wait_until(lambda: participant.position == before + 1, "the next episode")


def new_participant(host):
    return next(p for p in host.participants() if not p.code)


def open_study(page, host):
    page.goto(study_url(host))
    wait_connected(page)
    page.get_by_role("button", name="Start the study").wait_for(timeout=60_000)
    return new_participant(host)


def lines(path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def test_three_people_drive_whole_episodes_one_resumes_after_a_restart_and_the_report_pairs_with_eval(
        make_study, tmp_path):
    host = make_study(PROTOCOL)
    port = host.server.get_port()
    with headless_browser() as browser:
        for code, style in (("P-A", "greedy"), ("P-B", "early")):
            page = new_page(browser)
            participant = open_study(page, host)
            enter_code_and_start(page, participant, code)
            assert "Stop here" in page.inner_text("body") and "Teleop" not in page.inner_text("body")
            for episode in range(2):
                drive(page, participant, style)
                next_episode(page, participant)
            page.get_by_text("Your completion code").wait_for(timeout=30_000)
            assert "BASE-1" in page.inner_text("body")
            page.close()  # gone: only P-C's page reconnects to the restarted server

        # P-C: two steps into its first episode, then the server goes away.
        carol = new_page(browser)
        participant = open_study(carol, host)
        enter_code_and_start(carol, participant, "P-C")
        drive(carol, participant, "greedy", until_steps=2)
        pose_before = participant.app.session.stepper.pose
        host.close()

        host = make_study(PROTOCOL, port=port)  # a restart: the same record directory and port
        participant = open_study(carol, host)  # the same browser context: the same cookie
        enter_code_and_start(carol, participant, "P-C")
        wait_idle(participant)
        session = participant.app.session
        assert participant.position == 0 and session.stepper.steps == 2
        assert (session.stepper.pose.x, session.stepper.pose.y) == pytest.approx((pose_before.x, pose_before.y),
                                                                                 abs=1e-6)
        carol.get_by_text(f"step 3 of {MAX_STEPS}").wait_for(timeout=30_000)
        for episode in range(2):
            drive(carol, participant, "greedy")
            next_episode(carol, participant)
        carol.get_by_text("Your completion code").wait_for(timeout=30_000)

        other = new_page(browser)  # a fourth browser typing a code in use
        stranger = open_study(other, host)
        from tests.console.test_browser import text_input

        field = text_input(other, "Participant code")
        field.fill("P-A")
        field.press("Enter")
        wait_until(lambda: stranger.widgets["code"].value == "P-A", "the code to reach the server")
        other.get_by_role("button", name="Start the study").click()
        other.get_by_text("the code P-A is already in use in this study").first.wait_for(timeout=30_000)
        assert stranger.item is None and stranger.code == ""

    # -- by hand, from the recorded step lines ------------------------------------------------
    root = host.record_root
    folders = {f.name.split("-", 1)[1]: f for f in root.iterdir() if f.is_dir()}
    assert sorted(folders) == ["P-A", "P-B", "P-C"]
    hand = {}  # (code, episode_id) -> (success, spl, steps)
    for code, folder in folders.items():
        steps = [s for s in lines(folder / STEPS_FILE) if s["extras"].get("kind") == "episode"]
        assert not (folder / "decisions.jsonl").exists()  # no model, no human-vs-VLM decision rows
        results = {r["eval_episode_id"]: r for r in lines(folder / EPISODES_FILE) if r.get("outcome") != "abandoned"}
        for item, episode_id in enumerate(IDS):
            mine = [s for s in steps if s["extras"]["item"] == item]
            assert [s["event"]["index"] for s in mine] == list(range(len(mine)))  # nothing lost, nothing twice
            assert all(s["extras"]["eval_episode_id"] == episode_id and s["extras"]["block"] == "H" for s in mine)
            last = mine[-1]["event"]
            success = bool(last["executed"]["stop"] and last["outcome"]["in_region"] and len(mine) <= MAX_STEPS)
            path = math.fsum(s["event"]["outcome"]["distance_travelled_m"] for s in mine)  # a stop moves 0
            shortest = results[episode_id]["shortest_path_m"]
            spl = (1.0 if success else 0.0) * shortest / max(shortest, path)
            hand[code, episode_id] = (float(success), spl, len(mine))
            assert results[episode_id]["spl"] == pytest.approx(spl) and results[episode_id]["steps"] == len(mine)
    assert hand["P-B", IDS[0]][0] == 0.0 and hand["P-B", IDS[1]][0] == 0.0  # stopped early: failures
    assert any(hand[code, i][0] == 1.0 for code in ("P-A", "P-C") for i in IDS)  # stopped at the goal
    assert hand["P-C", IDS[0]][2] > 2  # the resumed episode went on past the cut

    from vlmnav_app.studies.baseline_report import paired_figures, summarise_baseline
    from vlmnav_app.studies.report import load_study

    data = load_study(root)
    pooled = next(r for r in summarise_baseline(data) if r["scope"] == "pooled")
    assert pooled["episodes"] == 6 and pooled["participants"] == 3
    assert pooled["success"] == pytest.approx(np.mean([v[0] for v in hand.values()]))
    assert pooled["spl"] == pytest.approx(np.mean([v[1] for v in hand.values()]))
    assert pooled["steps"] == pytest.approx(np.mean([v[2] for v in hand.values()]))
    people = [[hand[code, i] for i in IDS] for code in ("P-A", "P-B", "P-C")]
    assert (pooled["success_low"], pooled["success_high"]) == pytest.approx(
        hand_interval(people, lambda units: np.mean([v[0] for u in units for v in u])))

    # -- an eval run on the scene's first three episodes, the same step budget ---------------------
    from vlmnav_app.evaluation.runner import evaluate
    from vlmnav_app.evaluation.settings import EvalSettings

    run_dir = tmp_path / "eval-run"
    evaluate(EvalSettings.of(task="objectnav", method="vlmnav", vlm="oracle", scenes=("compact_flat",), episodes=3,
                          max_steps=MAX_STEPS, replay_images=False), run_dir, workers=1, progress=False)
    model = {r["episode_id"]: r for r in lines(run_dir / "episodes.jsonl")}
    assert set(IDS) < set(model) and len(model) == 3
    for code, folder in folders.items():  # the same starts and goals as eval: the same shortest paths
        for r in lines(folder / EPISODES_FILE):
            if r.get("outcome") != "abandoned":
                assert r["shortest_path_m"] == pytest.approx(model[r["eval_episode_id"]]["subtasks"][0]["shortest_path_m"])

    paired = paired_figures(data, model, str(run_dir))
    assert paired.paired == tuple(IDS) and paired.eval_only == 1 and paired.human_only == () and paired.inline == 0
    for k, name in enumerate(("success", "spl", "steps")):
        units = [(np.mean([hand[code, i][k] for code in ("P-A", "P-B", "P-C")]), float(model[i][name])) for i in IDS]
        diff = paired.figures[name]["difference"]
        assert diff.value == pytest.approx(np.mean([h - m for h, m in units]))
        assert paired.figures[name]["model"].value == pytest.approx(np.mean([m for _, m in units]))
        assert (diff.low, diff.high) == pytest.approx(hand_interval(units, lambda us: np.mean([h - m for h, m in us])))

    result = run_cli("report", str(root), "--against", str(run_dir), "--csv", str(tmp_path / "r.csv"))
    assert result.returncode == 0, result.stderr
    assert "human baseline" in result.stdout and "paired on 2 episode id(s)" in result.stdout
    assert "1 in the run but not played" in result.stdout
    exported = (tmp_path / "r.episodes.csv").read_text().splitlines()
    assert len(exported) == 1 + 6 and "model_spl" in exported[0]
    assert "difference" in (tmp_path / "r.baseline.csv").read_text().splitlines()[0]


def hand_interval(units, statistic, resamples: int = 2000):
    rng = np.random.default_rng(0)
    values = [statistic([units[i] for i in rng.integers(0, len(units), size=len(units))]) for _ in range(resamples)]
    return tuple(float(v) for v in np.percentile(values, [2.5, 97.5]))
