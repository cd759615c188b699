"""Episode blocks (`kind = "episode"`, the human baseline) in the protocol: what is accepted, the
one-line errors, and that decision blocks read as before; and the report's baseline figures on
hand-made result lines (abandoned lines skipped, the paired units and what was left out)."""

from __future__ import annotations

import json
import math

import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.evaluation.episode_io import load_episode_set
from vlmnav_app.evaluation.resources import episode_seed
from vlmnav_app.studies.protocol import parse_protocol

FILE = "episodes/objectnav_v1.json"
DECISIONS = {"name": "A", "condition": "blind", "episodes": [{"scene": "family_flat", "goal": "sofa"}]}
EPISODES = {"name": "H", "kind": "episode", "episode_file": FILE, "episode_ids": ["compact_flat-000", "corner_flat-000"]}


def one_block(block: dict):
    return parse_protocol({"blocks": [block]}).blocks[0]


def test_an_episode_block_takes_evals_episodes_exactly():
    block = one_block(EPISODES)
    assert block.kind == "episode" and block.teleop is False and block.max_steps == 40  # eval's ObjectNav budget
    episodes = {e.id: e for e in load_episode_set(FILE).episodes}
    for spec in block.episodes:
        source = episodes[spec.episode_id]
        assert spec.source == source and spec.source.start == source.start  # the Pose2D itself, radians
        assert spec.scene == source.scene and spec.goal == source.goals[0].category
        assert spec.seed == episode_seed(0, spec.episode_id)  # what `eval` resets it with


def test_episode_block_options_and_the_decision_block_default():
    block = one_block({**EPISODES, "teleop": True, "max_steps": 12})
    assert block.teleop and block.max_steps == 12
    inline = one_block({"name": "I", "kind": "episode", "episodes": [{"scene": "family_flat", "goal": "sofa", "seed": 3}]})
    assert inline.kind == "episode" and inline.episodes[0].episode_id is None and inline.max_steps == 40
    assert one_block(DECISIONS).kind == "decisions" and one_block({**DECISIONS, "kind": "decisions"}).kind == "decisions"
    protocol = parse_protocol({"blocks": [DECISIONS, EPISODES]})
    items = protocol.items_for(0)
    assert [(i.block, i.block_kind) for i in items] == [("A", "decisions"), ("H", "episode"), ("H", "episode")]
    blocks = protocol.to_json()["blocks"]
    assert blocks[0] == {"name": "A", "condition": "blind", "reveal": True, "episodes": 1, "show": []}  # as before
    assert blocks[1]["kind"] == "episode" and blocks[1]["episode_ids"] == EPISODES["episode_ids"]


@pytest.mark.parametrize("block, message", [
    ({**DECISIONS, "kind": "trajectory"}, "blocks[0]: kind must be one of decisions, episode"),
    ({**DECISIONS, "teleop": True}, 'blocks[0]: teleop is for kind = "episode" blocks only'),
    ({**DECISIONS, "max_steps": 5}, 'blocks[0]: max_steps is for kind = "episode" blocks only'),
    ({**DECISIONS, "episode_ids": ["x"]}, 'blocks[0]: episode_ids is for kind = "episode" blocks only'),
    ({**EPISODES, "episode_ids": ["compact_flat-000", "nowhere-007"]},
     "blocks[0]: episode_ids: 'nowhere-007' is not an episode of episodes/objectnav_v1.json"),
    ({**EPISODES, "episode_ids": ["compact_flat-000", "compact_flat-000"]}, "names an episode twice"),
    ({**EPISODES, "episode_ids": []}, "episode_ids must be a list of episode ids"),
    ({k: v for k, v in EPISODES.items() if k != "episode_file"}, "episode_file must name an eval episode file"),
    ({**EPISODES, "episode_file": "episodes/goat_v1.json"}, "holds goat episodes"),
    ({**EPISODES, "episode_file": "no/such.json"}, "blocks[0]: episode_file: no/such.json: file not found"),
    ({**EPISODES, "condition": "blind"}, "condition is for decision blocks"),
    ({**EPISODES, "teleop": "yes"}, "teleop must be true or false"),
    ({**EPISODES, "max_steps": 0}, "max_steps must be a whole number from 1 to 500"),
    ({**EPISODES, "episodes": [{"scene": "family_flat", "goal": "sofa"}]}, "either episodes or episode_file"),
    ({**EPISODES, "reveal": True}, "reveal is for decision blocks"),
    ({**EPISODES, "colour": "red"}, "unknown key 'colour'"),
])
def test_one_line_errors(block, message):
    with pytest.raises(UserError) as error:
        parse_protocol({"blocks": [block]})
    assert message in str(error.value) and "\n" not in str(error.value)


def test_the_example_protocol_with_an_episode_block_loads_and_checks():
    from pathlib import Path

    from vlmnav_app.studies.host import check_protocol
    from vlmnav_app.studies.protocol import load_protocol

    protocol = load_protocol(Path(__file__).resolve().parents[2] / "studies" / "human_baseline.toml")
    check_protocol(protocol)
    assert [b.kind for b in protocol.blocks] == ["episode"]


# -- the report on hand-made lines -----------------------------------------------------------------


def result(code, number, item, episode_id, success, spl, steps, outcome=None, legacy=False):
    """A study's episode line; `legacy`: as the console wrote it before the run format (the eval
    episode's id under "episode_id", the console's episode schema)."""
    ids = {"schema": "vlmnav-console-episode/1", "episode_id": episode_id} if legacy else \
        {"schema": "vlmnav-run-episode/1", "episode_id": f"s{code} #{item + 1}", "eval_episode_id": episode_id}
    return {"kind": "episode", "participant": code, "participant_number": number, "block": "H", "item": item,
            **ids, "scene": "compact_flat", "outcome": outcome or ("success" if success else "stopped"),
            "success": success, "spl": spl, "steps": steps, "path_length_m": 3.0, "shortest_path_m": 2.0}


def test_the_baseline_figures_skip_abandoned_lines_and_say_what_was_paired(tmp_path):
    from vlmnav_app.studies.baseline_report import load_eval_run, paired_figures, summarise_baseline
    from vlmnav_app.studies.report import load_study

    (tmp_path / "study.json").write_text(json.dumps({"title": "t"}))
    lines = {
        "p001-A": [result("A", 1, 0, "e1", False, 0.0, 2, "abandoned"), result("A", 1, 0, "e1", True, 0.5, 6),
                   result("A", 1, 1, "e2", False, 0.0, 3)],
        "p002-B": [result("B", 2, 0, "e1", True, 0.8, 4, legacy=True), result("B", 2, 1, "e2", True, 0.6, 5),
                   result("B", 2, 2, None, True, 1.0, 2)],
    }
    for folder, rows in lines.items():
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows)
                                                         + '{"kind": "episode", "participant": 7}\n')
    data = load_study(tmp_path)
    assert data.bad_lines == 2  # the two malformed lines, counted
    pooled = next(r for r in summarise_baseline(data) if r["scope"] == "pooled")
    assert pooled["episodes"] == 5 and pooled["success"] == pytest.approx(4 / 5)
    assert pooled["spl"] == pytest.approx((0.5 + 0.0 + 0.8 + 0.6 + 1.0) / 5) and pooled["steps"] == pytest.approx(4.0)

    run = tmp_path / "run"
    run.mkdir()
    (run / "episodes.jsonl").write_text("".join(json.dumps({"episode_id": i, "success": s, "spl": p, "steps": n}) + "\n"
                                                for i, s, p, n in (("e1", 1.0, 0.9, 7), ("e3", 0.0, 0.0, 40))))
    paired = paired_figures(data, load_eval_run(run), str(run))
    assert paired.paired == ("e1",) and paired.human_only == ("e2",) and paired.eval_only == 1 and paired.inline == 1
    assert paired.figures["spl"]["difference"].value == pytest.approx((0.5 + 0.8) / 2 - 0.9)
    assert paired.figures["steps"]["difference"].value == pytest.approx(5.0 - 7.0)
    assert paired.figures["success"]["difference"].flags == ("n=1: no interval",)
    assert math.isclose(paired.figures["success"]["human"].value, 1.0)
    with pytest.raises(UserError, match="no episodes.jsonl"):
        load_eval_run(tmp_path / "p001-A" / "nothing")


def test_stop_here_and_teleop_are_refused_outside_an_episode_block_that_allows_them(tmp_path):
    from vlmnav_app.studies.participant import Participant
    from vlmnav_app.studies.roster import Roster

    protocol = parse_protocol({"blocks": [DECISIONS, EPISODES]})
    participant = Participant(protocol, Roster(tmp_path))
    participant.items, participant.position = protocol.items_for(0), 0  # the decision block
    with pytest.raises(UserError, match="no Stop here in this block"):
        participant.stop_here()
    participant.position = 1  # an episode block without teleop
    with pytest.raises(UserError, match="teleop moves are not allowed"):
        participant.teleop("left")


def test_pressing_the_recorded_inputs_again_teleop_included_rebuilds_the_episode(tmp_path):
    """Resume's replay (baseline.replay_inputs) on the console's own session: numbers, teleop
    moves and Stop here, recorded by the study recorder, pressed again in a fresh session."""
    from dataclasses import replace

    from tests.console.conftest import console_settings
    from vlmnav_app.core.recorder import STEPS_FILE, read_jsonl
    from vlmnav_app.web.episode_session import EpisodeSession
    from vlmnav_app.studies.baseline import StudyRecorder, press, replay_inputs
    from vlmnav_app.types import Goal

    settings = replace(console_settings(mode="manual"), record_dir=None)
    episode = load_episode_set(FILE).episodes[0]

    def fresh():
        session = EpisodeSession(settings)
        session.load(scene=episode.scene)
        session.mode, session.ask_vlm_in_manual = "manual", False
        return session

    def begin(session):
        return lambda: session.start_episode(Goal.of_category("sofa"), seed=1, start=episode.start, max_steps=6)

    first = fresh()
    recorder = StudyRecorder(tmp_path)
    first.set_recorder(recorder)
    begin(first)()
    for human_input in ("teleop:left", None, "teleop:forward", None, "stop"):
        if human_input is None:
            human_input = first.pending.candidates[-1].number
        recorder.step_extra = {"kind": "episode", "item": 0, "human_input": human_input}
        press(first, human_input)
    lines = read_jsonl(tmp_path / STEPS_FILE)[0]
    inputs = [line["extras"]["human_input"] for line in lines]
    assert inputs[:2] == ["teleop:left", inputs[1]] and isinstance(inputs[1], int)
    assert first.stepper.done and first.stepper.teleop_moves == 2

    second = fresh()
    assert replay_inputs(second, lines[:3], begin(second))  # cut off after three inputs
    assert second.stepper.steps == 1 and second.stepper.teleop_moves == 2 and not second.stepper.done
    third = fresh()
    assert replay_inputs(third, lines, begin(third))
    assert third.stepper.done and third.stepper.values()["spl"] == first.stepper.values()["spl"]
    assert third.stepper.values()["path_length_m"] == first.stepper.values()["path_length_m"]
    first.close(), second.close(), third.close()
