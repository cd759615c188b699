import json
import math
import subprocess
import sys
import threading

import numpy as np
import pytest

from vlmnav_app.errors import UserError
from vlmnav_app.method import STOP_CHOICE, MethodSettings, StepRecord, make_agent
from vlmnav_app.types import Goal, Pose2D
from vlmnav_app.vlm.protocol import VLMResponse

from tests.conftest import RaisingBackend

from . import synthetic as S
from .policies import ScriptedPolicy

SOFA = Goal(kind="object", category="sofa")


def corridor_obs(pose=Pose2D(0, 0, 0), scene=None, k=None):
    return S.render(scene or S.corridor(half_width=1.0), pose, k)


def agent_with(policy, name="vlmnav", settings=None, goal=SOFA):
    agent = make_agent(name, settings or MethodSettings(), policy)
    agent.reset(goal)
    return agent


def test_vlmnav_step_through_the_contract():
    policy = ScriptedPolicy(action_text="The corridor leads on. {'action': 1}")
    agent = agent_with(policy)
    obs = corridor_obs()
    proposal = agent.propose(obs)
    assert policy.calls == []  # propose never calls the backend
    moves = [c for c in proposal.candidates if c.kind == "move"]
    assert [c.number for c in moves] == list(range(1, len(moves) + 1))
    assert all(0.75 < c.r <= 1.7 for c in moves)
    assert [c.theta for c in moves] == sorted((c.theta for c in moves), reverse=True)
    assert 0 in proposal.valid_actions  # turn-around offered on the first step
    assert f"Valid actions: {', '.join(map(str, proposal.valid_actions))}." in proposal.action_prompt
    assert agent.map.tile_count == 0  # the map changes only at commit

    decision = agent.decide(proposal)
    assert decision.valid and decision.action == 1 and decision.fallback == "fallback:none"
    assert decision.stop_answer is False and not decision.stop
    assert "{'action': 1}" in decision.answer_text

    action = agent.commit(proposal, decision)
    assert (action.theta, action.r) == pytest.approx((moves[0].theta, moves[0].r))
    assert agent.step_index == 1 and agent.map.tile_count > 0
    record = agent.last_record
    assert record.executed == {"number": 1, "chooser": "vlm", "kind": "move", "theta": action.theta, "r": action.r, "stop": False}
    data = json.loads(record.to_json())
    assert [call["kind"] for call in data["calls"]] == ["action", "stop"]
    assert data["calls"][0]["prompt"] == proposal.action_prompt
    assert data["calls"][0]["raw_text"] == "The corridor leads on. {'action': 1}"
    assert data["calls"][0]["images"][0]["encoding"] == "raw-rgb" and len(data["calls"][0]["images"][0]["sha256"]) == 64
    assert data["calls"][1]["image_roles"] == ["current-raw"]
    assert data["model"] == "scripted-1"
    assert StepRecord.from_dict(data).to_dict() == record.to_dict()
    with pytest.raises(UserError, match="already committed"):
        agent.commit(proposal, decision)


def test_calls_carry_context_for_the_oracle():
    policy = ScriptedPolicy()
    agent = agent_with(policy)
    proposal = agent.propose(corridor_obs(Pose2D(2.0, 0.5, 0.3)))
    agent.decide(proposal)
    action_call = next(c for c in policy.calls if c["kind"] == "action")
    context = action_call["context"]
    assert context.valid_actions == proposal.valid_actions
    assert context.pose == (2.0, 0.5, 0.3)
    for candidate in proposal.candidates:
        if candidate.kind == "move":
            x = 2.0 + candidate.r * math.cos(0.3 + candidate.theta)
            y = 0.5 + candidate.r * math.sin(0.3 + candidate.theta)
            assert context.endpoints[candidate.number] == pytest.approx((x, y))
        else:
            assert context.endpoints[candidate.number] is None


class BarrierPolicy(ScriptedPolicy):
    """Each call waits until the other call has started: sequential calls would break it."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.barrier = threading.Barrier(2, timeout=10)

    def generate(self, images, prompt, *, system="", context=None):
        try:
            self.barrier.wait()
        except threading.BrokenBarrierError:
            return VLMResponse(text="", error="calls did not overlap")
        return super().generate(images, prompt, system=system, context=context)


def test_action_and_stop_calls_run_concurrently():
    policy = BarrierPolicy()
    agent = agent_with(policy)
    decision = agent.decide(agent.propose(corridor_obs()))
    assert decision.record.errors == []
    assert {c["kind"] for c in policy.calls} == {"action", "stop"}
    assert len({c["thread"] for c in policy.calls}) == 2


@pytest.mark.parametrize(
    "policy, reason",
    [
        (ScriptedPolicy(action_text="I am not sure where to go."), "no {'action'"),
        (ScriptedPolicy(action_text="{'action': 42}"), "not one of the valid actions"),
        (RaisingBackend(), "backend raised RuntimeError"),
    ],
)
def test_invalid_answer_runs_a_named_fallback(policy, reason):
    agent = agent_with(policy)
    proposal = agent.propose(corridor_obs())
    decision = agent.decide(proposal)
    assert not decision.valid and reason in decision.reason
    assert decision.fallback in ("fallback:longest_unexplored", "fallback:longest")
    chosen = proposal.candidate(decision.action)
    longest = max(c.r for c in proposal.candidates if c.kind == "move")
    assert chosen.kind == "move" and chosen.r == pytest.approx(longest)
    action = agent.commit(proposal, decision)
    assert action.r == pytest.approx(chosen.r)  # not a silent 0.2 m step
    record = agent.last_record
    assert record.fallback == decision.fallback and record.action_reason == decision.reason
    assert record.stop_answer is None or isinstance(record.stop_answer, bool)


def test_fallback_policies():
    agent = agent_with(ScriptedPolicy(action_text="?"), settings=MethodSettings(fallback="turn_around"))
    proposal = agent.propose(corridor_obs())
    decision = agent.decide(proposal)
    assert decision.fallback == "fallback:turn_around" and decision.action == 0
    assert agent.commit(proposal, decision).theta == pytest.approx(math.pi)
    agent = agent_with(ScriptedPolicy(action_text="?"), settings=MethodSettings(fallback="stay"))
    proposal = agent.propose(corridor_obs())
    decision = agent.decide(proposal)
    assert decision.fallback == "fallback:stay" and decision.action is None
    action = agent.commit(proposal, decision)
    assert (action.theta, action.r, action.stop) == (0.0, 0.0, False)


def test_two_yes_answers_stop_and_the_first_yes_offers_short_moves():
    policy = ScriptedPolicy(stop_texts=("{'done': 1}", "I am right by the sofa. {'done': 1}"))
    agent = agent_with(policy)
    obs = S.render(S.open_floor(), Pose2D(0, 0, 0))
    first = agent.propose(obs)
    assert first.phase == "explore"
    decision = agent.decide(first)
    assert decision.stop_answer is True and not decision.stop
    agent.commit(first, decision)
    assert agent.stop_tracker.confirming

    second = agent.propose(obs)
    assert second.phase == "confirm"
    moves = [c for c in second.candidates if c.kind == "move"]
    assert [math.degrees(c.theta) for c in moves] == pytest.approx([45.85, 11.46, -11.46, -45.85], abs=0.01)
    assert all(c.r <= 1.5 + 1e-9 for c in moves)
    decision = agent.decide(second)
    assert decision.stop
    action = agent.commit(second, decision)
    assert action.stop and agent.last_record.executed["kind"] == "stop"


def test_a_no_after_a_yes_returns_to_exploring():
    agent = agent_with(ScriptedPolicy(stop_texts=("{'done': 1}", "{'done': 0}", "{'done': 0}")))
    obs = corridor_obs()
    for expected in ("explore", "confirm", "explore"):
        proposal = agent.propose(obs)
        assert proposal.phase == expected
        agent.commit(proposal, agent.decide(proposal))


def test_human_override_and_manual_stop():
    agent = agent_with(ScriptedPolicy(action_text="{'action': 1}"))
    proposal = agent.propose(corridor_obs())
    decision = agent.decide(proposal)
    last = max(proposal.valid_actions)
    action = agent.commit(proposal, decision, chosen=last, chooser="human")
    assert action.theta == pytest.approx(proposal.candidate(last).theta)
    assert agent.last_record.executed["chooser"] == "human" and agent.last_record.action == 1

    proposal = agent.propose(corridor_obs())
    with pytest.raises(UserError, match="not offered"):
        agent.commit(proposal, None, chosen=99, chooser="human")
    assert agent.commit(proposal, None, chosen=STOP_CHOICE, chooser="human").stop


def test_turn_around_cooldown():
    agent = agent_with(ScriptedPolicy(action_text="{'action': 0}"))
    obs = corridor_obs()
    offered = []
    for _ in range(4):
        proposal = agent.propose(obs)
        offered.append(0 in proposal.valid_actions)
        agent.commit(proposal, agent.decide(proposal))
    assert offered == [True, False, False, True]
    assert agent.last_turn_around_step == 3


def test_stuck_agent_is_always_offered_turn_around():
    wall = S.Scene([S.wall_x(0.45, -3, 3)])
    agent = agent_with(ScriptedPolicy(action_text="{'action': 0}"))
    proposal = agent.propose(S.render(wall, Pose2D(0, 0, 0)))
    assert proposal.valid_actions == (0,)
    assert "Valid actions: 0." in proposal.action_prompt
    agent.commit(proposal, agent.decide(proposal))
    # stuck again right after turning around: turn-around is still offered (with side turns)
    proposal = agent.propose(S.render(wall, Pose2D(0, 0, 0)))
    assert proposal.valid_actions == (0, 1, 2)


# Walls 0.45 m ahead and 0.45 m behind, open to both sides: no move on either facing, because the
# floor is seen only from ~0.4 m ahead. Turn-around alone flips between the two facings forever.
BOXED = S.Scene([S.wall_x(0.45, -4, 4), S.wall_x(-0.45, -4, 4)])


def _next_pose(pose: Pose2D, action) -> Pose2D:
    return Pose2D(pose.x + action.r * math.cos(pose.yaw + action.theta), pose.y + action.r * math.sin(pose.yaw + action.theta), pose.yaw + action.theta)


def _run_boxed(settings, answers):
    script = iter(answers)
    agent = agent_with(ScriptedPolicy(action_fn=lambda context: f"{{'action': {next(script)}}}"), settings=settings)
    pose, offered, kinds = Pose2D(0, 0, 0), [], []
    for _ in answers:
        proposal = agent.propose(S.render(BOXED, pose))
        offered.append(proposal.valid_actions)
        action = agent.commit(proposal, agent.decide(proposal))
        kinds.append(agent.last_record.executed["kind"])
        pose = _next_pose(pose, action)
    return agent.propose(S.render(BOXED, pose)), offered, kinds


def test_boxed_in_on_both_facings_no_longer_loops():
    final, offered, kinds = _run_boxed(MethodSettings(), [0, 1])
    assert offered == [(0,), (0, 1, 2)]  # stuck, turned around, stuck again: side turns offered
    assert kinds == ["turn_around", "side_turn"]
    moves = [c for c in final.candidates if c.kind == "move"]
    assert moves, "after the quarter turn the open side offers moves"
    assert final.obs.pose.yaw == pytest.approx(math.pi + math.pi / 2)
    assert all(abs(c.endpoint[0]) < 0.45 - 0.17 for c in moves)  # between the walls

    # without side turns the same pose only ever offers turn-around: the loop the option removes
    _, offered_off, _ = _run_boxed(MethodSettings().with_overrides(proposer={"side_turns": False}), [0, 0, 0])
    assert offered_off == [(0,), (0,), (0,)]


def test_side_turns_prompt_drawing_and_context():
    agent = agent_with(ScriptedPolicy(action_text="{'action': 0}"))
    first = agent.propose(S.render(BOXED, Pose2D(0, 0, 0)))
    agent.commit(first, agent.decide(first))
    proposal = agent.propose(S.render(BOXED, Pose2D(0, 0, math.pi)))
    left, right = proposal.candidate(1), proposal.candidate(2)
    assert (left.kind, right.kind) == ("side_turn", "side_turn")
    assert left.action().theta == pytest.approx(math.pi / 2) and left.action().r == 0.0
    assert right.action().theta == pytest.approx(-math.pi / 2)
    text = proposal.action_prompt
    assert "Valid actions: 0, 1, 2." in text
    assert "Action 1, drawn near the top left corner, TURNS YOU 90 DEGREES LEFT in place" in text
    assert "Action 2, drawn near the top right corner, TURNS YOU 90 DEGREES RIGHT in place" in text
    context = proposal.action_context()
    assert context.valid_actions == (0, 1, 2)
    assert context.endpoints == {0: None, 1: None, 2: None}
    assert context.turns == pytest.approx({0: math.pi, 1: math.pi / 2, 2: -math.pi / 2})
    # drawn: the top corners change, and the chosen one turns green
    raw, drawn = proposal.obs.rgb, proposal.annotated
    h, w = raw.shape[:2]
    top_left, top_right = (slice(0, h // 3), slice(0, w // 6)), (slice(0, h // 3), slice(w - w // 6, w))
    assert np.any(drawn[top_left] != raw[top_left]) and np.any(drawn[top_right] != raw[top_right])
    green = proposal.annotated_with(2)[top_right]
    assert np.any(np.all(green == (0, 255, 0), axis=-1))
    # an invalid answer falls back to a side turn, not back to the facing just left
    agent.backend = ScriptedPolicy(action_text="no idea")
    decision = agent.decide(proposal)
    assert (decision.action, decision.fallback) == (1, "fallback:side_turn")


def test_oracle_values_a_side_turn_by_the_heading_it_faces():
    from vlmnav_app.vlm.oracle import OracleBackend
    from vlmnav_app.vlm.protocol import CallContext

    class PointGoal:  # straight-line distance to (0, -5): a real GoalField, obstacle-free
        def distance(self, x, y):
            return math.hypot(x, y + 5.0)

        def in_region(self, x, y):
            return self.distance(x, y) < 0.5

    oracle = OracleBackend()
    oracle.set_goal_field(PointGoal())
    context = CallContext(kind="action", valid_actions=(0, 1, 2), endpoints={0: None, 1: None, 2: None},
                          pose=(0.0, 0.0, math.pi), turns={0: math.pi, 1: math.pi / 2, 2: -math.pi / 2})
    # facing -x, the goal is to the left (-y): turn left (1)
    assert "{'action': 1}" in oracle.generate([], "", context=context).text
    context = CallContext(kind="action", valid_actions=(0, 1, 2), endpoints={0: None, 1: None, 2: None},
                          pose=(0.0, 0.0, 0.0), turns={0: math.pi, 1: math.pi / 2, 2: -math.pi / 2})
    assert "{'action': 2}" in oracle.generate([], "", context=context).text  # facing +x: right


def test_every_offered_number_is_drawn():
    agent = agent_with(ScriptedPolicy())
    k = S.intrinsics(640, 360)
    proposal = agent.propose(corridor_obs(k=k))
    for candidate in proposal.candidates:
        if candidate.kind == "move":
            u, v = candidate.pixel
            assert 0.04 * 640 <= u <= 0.96 * 640 and 0.04 * 360 <= v <= 0.96 * 360
            assert not np.array_equal(proposal.annotated[int(v), int(u)], proposal.obs.rgb[int(v), int(u)])


def test_wo_nav_offers_the_static_arrows_where_drawable():
    agent = agent_with(ScriptedPolicy(), "wo_nav")
    proposal = agent.propose(corridor_obs())
    moves = [c for c in proposal.candidates if c.kind == "move"]
    assert [round(math.degrees(c.theta), 1) for c in moves] == [64.8, 50.4, 0.0, -50.4, -64.8]
    assert all(c.r == 1.7 and c.explored is None for c in moves)
    assert proposal.navigability is None
    narrow = agent_with(ScriptedPolicy(), "wo_nav")
    proposal = narrow.propose(corridor_obs(k=S.intrinsics(640, 360, hfov_deg=82)))
    moves = [c for c in proposal.candidates if c.kind == "move"]
    assert 1 <= len(moves) < 5 and [c.number for c in moves] == list(range(1, len(moves) + 1))


def test_prompt_only_describes_actions_in_text_on_the_raw_image():
    agent = agent_with(ScriptedPolicy(action_text="{'action': 2}"), "prompt_only")
    obs = corridor_obs()
    proposal = agent.propose(obs)
    assert proposal.valid_actions == (0, 1, 2, 3)
    assert proposal.action_images[0] is obs.rgb
    assert "1: turn left about 50 degrees, then move forward 1.7 m" in proposal.action_prompt
    assert "2: move forward 1.7 m" in proposal.action_prompt
    action = agent.commit(proposal, agent.decide(proposal))
    assert (action.theta, action.r) == pytest.approx((0.0, 1.7))


def test_pivot_runs_three_iterations_of_three_calls():
    policy = ScriptedPolicy()
    agent = agent_with(policy, "pivot")
    obs = corridor_obs()
    proposal = agent.propose(obs)
    assert proposal.valid_actions == tuple(range(1, 9))
    assert all(c.kind == "move" for c in proposal.candidates)  # no turn-around
    decision = agent.decide(proposal)
    pivot_calls = [c for c in policy.calls if c["kind"] == "pivot"]
    assert len(pivot_calls) == 9 and sum(c["kind"] == "stop" for c in policy.calls) == 1
    assert [len(c["context"].valid_actions) for c in pivot_calls] == [8] * 3 + [6] * 3 + [4] * 3
    assert [c["context"].pick for c in pivot_calls] == [4] * 3 + [3] * 3 + [2] * 3
    iterations = decision.record.details["pivot_iterations"]
    assert [len(it["samples"]) for it in iterations] == [8, 6, 4]
    assert decision.valid and decision.action == 1  # the scripted policy always ranks label 1 first
    action = agent.commit(proposal, decision)
    chosen = next(c for c in decision.candidates if c.number == 1)
    assert action.r == pytest.approx(1.7) and action.theta == pytest.approx(chosen.theta)
    assert len(decision.record.calls) == 10


def test_pivot_without_valid_labels_moves_toward_the_mean():
    class Silent(ScriptedPolicy):
        def generate(self, images, prompt, *, system="", context=None):
            if context.kind == "pivot":
                return VLMResponse(text="no idea")
            return super().generate(images, prompt, system=system, context=context)

    agent = agent_with(Silent(), "pivot")
    proposal = agent.propose(corridor_obs())
    decision = agent.decide(proposal)
    assert decision.fallback == "fallback:pivot_mean" and decision.action == 0
    assert agent.commit(proposal, decision).r == pytest.approx(1.7)


def test_history_adds_past_views_and_actions():
    settings = MethodSettings().with_overrides(history={"frames": 2})
    policy = ScriptedPolicy()
    agent = agent_with(policy, settings=settings)
    obs = corridor_obs()
    for _ in range(3):
        proposal = agent.propose(obs)
        agent.commit(proposal, agent.decide(proposal))
    assert len(proposal.action_images) == 3
    assert proposal.action_image_roles == ("history-2", "history-1", "current-annotated")
    assert "Images 1-2 are your 2 most recent views" in proposal.action_prompt
    assert "(image 3)" in proposal.action_prompt


def test_image_goal_is_sent_with_both_calls():
    goal_image = np.full((64, 64, 3), 200, np.uint8)
    agent = agent_with(ScriptedPolicy(), goal=Goal(kind="image", image=goal_image, instance_id="sofa_1"))
    proposal = agent.propose(corridor_obs())
    assert proposal.action_images[-1] is goal_image and proposal.action_image_roles[-1] == "goal"
    assert proposal.stop_images[-1] is goal_image
    assert "sofa_1" not in proposal.action_prompt + proposal.stop_prompt
    assert agent.last_record is None


def test_pipeline_images_and_map_render():
    agent = agent_with(ScriptedPolicy())
    proposal = agent.propose(corridor_obs())
    images = proposal.pipeline_images()
    assert {"annotated", "navigability", "rays", "grid", "map"} <= set(images)
    assert all(image.dtype == np.uint8 and image.ndim == 3 for image in images.values())
    assert agent.render_map(proposal).shape == (400, 400, 3)


def test_make_agent_rejects_unknown_names_and_missing_backends():
    with pytest.raises(UserError, match="unknown method"):
        make_agent("nope", MethodSettings(), ScriptedPolicy())
    with pytest.raises(UserError, match="needs a backend"):
        make_agent("vlmnav", MethodSettings(), None)
    with pytest.raises(UserError, match="no goal"):
        make_agent("vlmnav", MethodSettings(), ScriptedPolicy()).propose(corridor_obs())


def test_settings_round_trip_and_overrides():
    settings = MethodSettings().with_overrides(navigability={"mode": "ray"}, proposer={"turn_around": "when_stuck"})
    again = MethodSettings.from_dict(json.loads(json.dumps(settings.to_dict())))
    assert again == settings and again.navigability.mode == "ray"
    with pytest.raises(ValueError, match="unknown"):
        MethodSettings.from_dict({"navigability": {"bogus": 1}})


def test_the_method_imports_no_simulator_ui_or_network_library():
    code = (
        "import sys, vlmnav_app.method, vlmnav_app.method.agents, vlmnav_app.bench.method_perf\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('pybullet', 'viser', 'google', 'openai', 'httpx', 'requests', 'urllib3', 'aiohttp', 'websockets'))\n"
        "print(','.join(bad))"
    )
    output = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert output == ""


def test_a_first_yes_redraws_the_step_with_the_confirmation_moves():
    """The public code's order: a first yes replaces the concurrent exploring answer by one
    chosen among the short confirmation moves, on the same view."""
    obs = S.render(S.open_floor(), Pose2D(0, 0, 0))
    policy = ScriptedPolicy(stop_texts=("{'done': 1}",))
    agent = agent_with(policy)
    proposal = agent.propose(obs)
    decision = agent.decide(proposal)
    assert decision.stop_answer is True and not decision.stop
    assert [c.kind for c in decision.record.calls] == ["action", "stop", "action"]
    confirm = [c for c in decision.candidates if c.kind == "move"]
    assert [math.degrees(c.theta) for c in confirm] == pytest.approx([45.85, 11.46, -11.46, -45.85], abs=0.01)
    action = agent.commit(proposal, decision)
    assert (action.theta, action.r) == (confirm[0].theta, confirm[0].r)  # "{'action': 1}" of the redraw
    assert action.r <= 1.5 + 1e-9 and decision.record.details["first_yes_redraw"]
    assert proposal.phase == "explore" and decision.record.phase == "confirm"  # what was chosen among

    old = agent_with(ScriptedPolicy(stop_texts=("{'done': 1}",)),
                     settings=MethodSettings().with_overrides(stop={"first_yes_redraw": False}))
    proposal = old.propose(obs)
    decision = old.decide(proposal)
    assert decision.candidates is None and len(decision.record.calls) == 2 and decision.record.phase == "explore"
    assert old.commit(proposal, decision).r == proposal.candidate(1).r  # the exploring move


@pytest.mark.parametrize("name", ["vlmnav", "wo_nav", "prompt_only", "pivot"])
def test_an_image_goal_is_named_only_when_the_setting_says_so(name):
    obs = corridor_obs()
    goal = Goal(kind="image", category="chair", instance_id="chair_1", image=np.zeros((8, 8, 3), np.uint8))
    paper = agent_with(ScriptedPolicy(), name=name, goal=goal).propose(obs)
    for text in (paper.action_prompt, paper.stop_prompt):
        assert "the specific object shown in the goal image" in text and "CHAIR shown" not in text
    named_settings = MethodSettings().with_overrides(prompt={"image_goal_names_object": True})
    named = agent_with(ScriptedPolicy(), name=name, settings=named_settings, goal=goal).propose(obs)
    assert "the specific CHAIR shown in the goal image" in named.action_prompt
    assert "the specific CHAIR shown in the goal image" in named.stop_prompt


def test_wo_nav_keeps_its_static_arrows_after_a_first_yes_like_the_code():
    obs = corridor_obs(scene=S.open_floor())
    agent = agent_with(ScriptedPolicy(stop_texts=("{'done': 1}", "{'done': 0}")), name="wo_nav")
    first = agent.propose(obs)
    decision = agent.decide(first)
    assert decision.candidates is None and len(decision.record.calls) == 2  # nothing to redraw
    agent.commit(first, decision)
    second = agent.propose(obs)
    assert second.phase == "confirm"
    assert [c.theta for c in second.candidates if c.kind == "move"] == [c.theta for c in first.candidates if c.kind == "move"]
    blind = agent_with(ScriptedPolicy(stop_texts=("{'done': 1}",)), name="wo_nav",
                       settings=MethodSettings().with_overrides(static={"wo_nav_confirm_arrows": True}))
    decision = blind.decide(blind.propose(obs))
    assert [c.r for c in decision.candidates if c.kind == "move"] == [1.5] * 4


def test_prompt_only_offers_turn_around_every_step_like_the_code():
    agent = agent_with(ScriptedPolicy(action_text="{'action': 0}"), name="prompt_only")
    obs = corridor_obs()
    for _ in range(3):  # turning around every step: VLMnav's cooldown would withhold 0
        proposal = agent.propose(obs)
        assert 0 in proposal.valid_actions
        agent.commit(proposal, agent.decide(proposal))


@pytest.mark.parametrize("name", ["vlmnav", "pivot"])
def test_a_steps_model_calls_run_in_threads_kept_for_the_next_steps(name):
    """The calls of a step overlap in threads of their own, and those threads are kept: a pool
    made per step started and ended them every step (a start waits for the GIL with episodes in
    flight)."""
    threads = []

    class Recording(ScriptedPolicy):
        def generate(self, *args, **kwargs):
            threads.append(threading.current_thread())  # the objects, so none is collected and reused
            return super().generate(*args, **kwargs)

    policy = Recording(delay_s=0.02)
    agent = agent_with(policy, name=name)
    obs = corridor_obs()
    for _ in range(5):
        agent.decide(agent.propose(obs))
    assert len(threads) >= 5 * 2 and threading.main_thread() not in threads
    assert all(thread.is_alive() for thread in threads), [t.name for t in threads]  # kept, not ended
    starts = sorted((c["start"], c["end"]) for c in policy.calls[:2])
    assert name != "vlmnav" or starts[1][0] < starts[0][1]  # a step's two calls overlapped


def test_a_number_chosen_on_a_redraw_without_moves_is_refused_as_not_offered():
    """A first yes redrawn where no confirmation move is drawable (a wall ahead, turn-around
    never offered) leaves the decision no candidates; a person's number on that redraw is
    refused like any number not offered, not a TypeError from iterating None."""
    wall = S.Scene([S.wall_x(0.45, -3, 3)])
    settings = MethodSettings().with_overrides(proposer={"turn_around": "never"})
    agent = agent_with(ScriptedPolicy(stop_texts=("{'done': 1}",)), settings=settings)
    proposal = agent.propose(S.render(wall, Pose2D(0, 0, 0)))
    decision = agent.decide(proposal)
    assert decision.redraw is not None and not decision.redraw.candidates and decision.candidates is None
    with pytest.raises(UserError, match="not offered"):
        agent.commit(proposal, decision, chosen=1, chooser="human", on_redraw=True)
    assert agent.commit(proposal, decision, chosen=STOP_CHOICE, chooser="human", on_redraw=True).stop
