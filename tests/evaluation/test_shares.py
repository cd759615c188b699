"""`eval --workers W [--concurrency N]`: each worker process gets its own share of the scenes,
so none builds them all, and episodes can be in flight in several processes at once; the
numbers equal a run in one process."""

from collections import Counter

import pytest

from vlmnav_app.evaluation.generate import GenerateSettings, generate_to_file
from vlmnav_app.evaluation.runner import evaluate
from vlmnav_app.evaluation.settings import EvalSettings
from vlmnav_app.evaluation import runner
from vlmnav_app.evaluation.shares import STEAL_NEW_SCENE_AT_LEAST, EpisodeDispatch, scene_shares, share_concurrency
from vlmnav_app.evaluation.store import read_lines

from tests.evaluation.test_runner import without_timing

SCENES = ("compact_flat", "corner_flat")


def test_every_scene_goes_to_one_share_balanced_by_episodes_in_the_runs_order():
    todo = ["a1", "b1", "a2", "c1", "a3", "b2"]
    scene_of = {"a1": "A", "a2": "A", "a3": "A", "b1": "B", "b2": "B", "c1": "C"}
    shares = scene_shares(todo, scene_of, 2)
    assert sorted(map(len, shares)) == [3, 3]
    for share in shares:
        assert share == sorted(share, key=todo.index)  # the run's order within a share
    owners = {scene_of[e]: i for i, share in enumerate(shares) for e in share}
    assert all(owners[scene_of[e]] == i for i, share in enumerate(shares) for e in share)
    assert sorted(e for share in shares for e in share) == sorted(todo)


def test_a_scene_is_split_when_there_are_fewer_scenes_than_workers():
    todo = [f"a{i}" for i in range(5)]
    shares = scene_shares(todo, {e: "A" for e in todo}, 2)
    assert sorted(map(len, shares)) == [2, 3] and sorted(sum(shares, [])) == todo
    assert len(scene_shares(["a0"], {"a0": "A"}, 4)) == 1  # never an empty share
    with pytest.raises(ValueError):
        scene_shares(todo, {e: "A" for e in todo}, 0)


def _scenes_in_two_shares(shares, scene_of):
    owners = {}
    for index, share in enumerate(shares):
        for episode_id in share:
            owners.setdefault(scene_of[episode_id], set()).add(index)
    return sorted(scene for scene, held_by in owners.items() if len(held_by) > 1)


def test_whole_scenes_that_balance_badly_are_cut_into_even_shares():
    """64 episodes of 5 scenes (13, 13, 13, 13, 12) onto 2 workers: whole scenes make 39
    against 25, so one worker would idle for the last part of a run the CPU limits. Cut, the
    shares are 32 and 32, and one scene is built by both workers."""
    scene_of = {f"{scene}{i}": scene for scene, count in zip("ABCDE", (13, 13, 13, 13, 12)) for i in range(count)}
    todo = sorted(scene_of, key=lambda e: (int(e[1:]), e[0]))  # the run's order: scenes interleaved
    shares = scene_shares(todo, scene_of, 2)
    assert sorted(map(len, shares)) == [32, 32]
    assert len(_scenes_in_two_shares(shares, scene_of)) == 1
    assert sorted(sum(shares, [])) == sorted(todo)
    for share in shares:
        assert share == sorted(share, key=todo.index)  # the run's order within a share
    three = scene_shares(todo, scene_of, 3)  # whole scenes: 26, 25, 13
    assert sorted(map(len, three)) == [20, 22, 22] and len(_scenes_in_two_shares(three, scene_of)) <= 2


def test_whole_scenes_are_kept_where_they_balance_well_enough():
    scene_of = {f"{scene}{i}": scene for scene, count in zip("ABCD", (10, 10, 9, 9)) for i in range(count)}
    shares = scene_shares(list(scene_of), scene_of, 2)
    assert sorted(map(len, shares)) == [19, 19] and _scenes_in_two_shares(shares, scene_of) == []
    scene_of = {f"{scene}{i}": scene for scene, count in zip("ABC", (10, 10, 11)) for i in range(count)}
    shares = scene_shares(list(scene_of), scene_of, 2)  # whole: 20 against 11; even: 16
    assert sorted(map(len, shares)) == [15, 16] and len(_scenes_in_two_shares(shares, scene_of)) == 1


def test_the_runs_episodes_in_flight_are_divided_by_share_size():
    """`--workers 2 --concurrency 32` over 5 scenes: shares of 39 and 25 episodes. With 32 at
    once in each, the larger share's last 7 would run a whole round of their own; divided by size,
    all 64 are in flight from the start."""
    assert share_concurrency([39, 25], 64) == [39, 25]
    assert share_concurrency([78, 50], 64) == [39, 25]
    assert share_concurrency([100, 60, 40], 12) == [5, 4, 3]  # largest remainders get the spare
    assert share_concurrency([35, 5], 2) == [1, 1]  # every share runs: at least one each
    assert share_concurrency([1, 98], 10) == [1, 9]  # never more than a share has
    assert share_concurrency([24, 16], 2) == [1, 1]  # --workers 2 alone: one episode per worker
    for sizes, in_flight in (([7, 3, 3], 5), ([13, 13, 13, 13, 12], 9), ([2, 50], 3)):
        counts = share_concurrency(sizes, in_flight)
        assert sum(counts) == in_flight and all(1 <= c <= s for c, s in zip(counts, sizes))
    with pytest.raises(ValueError):
        share_concurrency([3, 3, 3], 2)


def test_each_worker_is_handed_its_own_share_first_in_the_runs_order():
    scene_of = {"a1": "A", "a2": "A", "b1": "B", "b2": "B", "b3": "B"}
    dispatch = EpisodeDispatch([["a1", "a2"], ["b1", "b2", "b3"]], scene_of)
    assert [dispatch.next(0), dispatch.next(1), dispatch.next(0), dispatch.next(1)] == ["a1", "b1", "a2", "b2"]
    assert dispatch.left(0) == 0 and dispatch.left(1) == 1


def test_a_worker_done_with_its_share_takes_the_last_episodes_of_the_one_with_most_left():
    """Shares of equal counts need not take equal times: the worker done first takes over the
    other's episodes from the end (the owner keeps its next ones), a scene it has built first."""
    scene_of = {"a1": "A", "b1": "B", "b2": "B", "c1": "C", "b3": "B", "c2": "C", "c3": "C"}
    dispatch = EpisodeDispatch([["a1", "b1"], ["b2", "c1", "b3", "c2", "c3"]], scene_of)
    assert dispatch.next(0) == "a1" and dispatch.next(1) == "b2" and dispatch.next(0) == "b1"
    assert dispatch.next(0) == "b3"  # a scene worker 0 has built (B), though c3 is the last
    assert dispatch.next(0) == "c3"  # then the last: C is new to it, and the owner has 2 left
    assert dispatch.next(1) == "c1"
    assert dispatch.next(0) == "c2"  # C is built there now: even the owner's last one
    assert dispatch.next(0) is None and dispatch.next(1) is None
    assert dispatch.handed == [["a1", "b1", "b3", "c3", "c2"], ["b2", "c1"]]


def test_a_new_scene_is_taken_over_only_while_the_owner_has_enough_left():
    scene_of = {"a1": "A", "b1": "B", "b2": "B"}
    dispatch = EpisodeDispatch([["a1"], ["b1", "b2"]], scene_of)
    assert dispatch.next(0) == "a1" and dispatch.next(1) == "b1"
    assert dispatch.left(1) == 1 < STEAL_NEW_SCENE_AT_LEAST
    assert dispatch.next(0) is None  # one episode of a scene worker 0 never built: the owner runs it
    assert dispatch.next(1) == "b2" and dispatch.next(1) is None
    every = EpisodeDispatch([["a1"], ["b1", "b2"]], scene_of)  # every episode handed out exactly once
    handed = [every.next(w) for w in (0, 1, 0, 1, 0, 1)]
    assert sorted(e for e in handed if e) == ["a1", "b1", "b2"]


@pytest.fixture(scope="module")
def episode_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("episodes") / "two_scenes.json"
    generate_to_file(GenerateSettings(task="objectnav", per_scene=2, scenes=SCENES, seed=5), path)
    return path


def _run(episode_file, out, **how):
    settings = EvalSettings.of(method="vlmnav", vlm="oracle", width=128, height=72, max_steps=6,
                            episode_file=str(episode_file))
    result = evaluate(settings, out, progress=False, print_table=False, **how)
    episodes = {r["episode_id"]: without_timing(r) for r in read_lines(out / "episodes.jsonl")}
    steps = sorted((s["episode_id"], s["event"]["subtask"], s["event"]["index"], str(without_timing(s)))
                   for s in read_lines(out / "steps.jsonl"))
    return result, episodes, steps


@pytest.mark.slow
def test_two_workers_with_episodes_in_flight_build_one_share_each_and_match_one_process(episode_file, tmp_path):
    here, episodes_here, steps_here = _run(episode_file, tmp_path / "here")
    pool, episodes_pool, steps_pool = _run(episode_file, tmp_path / "pool", workers=2, concurrency=2)
    # Two processes, each built one scene: no scene was built twice.
    assert len(pool.worker_scenes) == 2
    built = Counter(name for scenes in pool.worker_scenes for name in scenes)
    assert built == Counter(SCENES)
    assert here.worker_scenes == []  # a run in this process starts no worker
    # The same numbers, episode for episode and step for step.
    assert pool.summary["episodes_run"] == 4 and pool.summary["episodes_failed"] == 0
    assert episodes_pool == episodes_here
    assert steps_pool == steps_here
    assert without_timing(pool.summary) == without_timing(here.summary)


def test_the_ray_executor_without_ray_installed_is_a_one_line_error(tmp_path):
    """Ray is an optional extra: without it `--executor ray` says how to get it, in one line,
    and leaves no run directory behind."""
    import subprocess
    import sys

    from tests.conftest import REPO

    code = ("import sys; sys.modules['ray'] = None; from vlmnav_app.cli import main; "
            f"sys.exit(main(['eval', '--method', 'vlmnav', '--vlm', 'oracle', '--executor', 'ray', '--out', {str(tmp_path / 'run')!r}]))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "pip install 'vlmnav-app[ray]'" in lines[0], result.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_a_worker_whose_share_ends_early_takes_over_the_others_last_episodes(tmp_path, monkeypatch):
    """Real worker processes, a lopsided split forced on the runner (one episode against seven):
    the worker with one episode does not idle while the other runs its seven one after another,
    it takes over some of them; the results are a run in one process's, episode for episode and
    step for step."""
    episodes = tmp_path / "eight.json"
    generate_to_file(GenerateSettings(task="objectnav", per_scene=4, scenes=SCENES, seed=5), episodes)
    here, episodes_here, steps_here = _run(episodes, tmp_path / "here")
    monkeypatch.setattr(runner, "scene_shares", lambda todo, scene_of, workers: [list(todo[:-1]), list(todo[-1:])])
    pool, episodes_pool, steps_pool = _run(episodes, tmp_path / "pool", workers=2)
    first, second = pool.worker_episodes
    assert len(second) > 1, pool.worker_episodes  # it took over some of the first share's
    assert sorted(first + second) == sorted(episodes_here) and not set(first) & set(second)
    assert episodes_pool == episodes_here and steps_pool == steps_here


@pytest.mark.slow
def test_worker_processes_start_while_the_runner_checks_the_episodes(episode_file, tmp_path, monkeypatch):
    """`--workers 2`: the two processes are started before the episodes are checked against
    their scenes (their imports take the other core meanwhile), and a run refused by that check
    leaves none of them behind."""
    import json
    import multiprocessing

    from vlmnav_app.errors import UserError

    alive_during_check = []
    real_check = runner.check_against_scenes

    def watched(selection, *args, **kwargs):
        alive_during_check.append(len(multiprocessing.active_children()))
        return real_check(selection, *args, **kwargs)

    monkeypatch.setattr(runner, "check_against_scenes", watched)
    _run(episode_file, tmp_path / "pool", workers=2)
    assert alive_during_check == [2]

    data = json.loads(episode_file.read_text())
    data["episodes"][0]["goals"][0]["category"] = "no such category"  # the check refuses it
    broken_file = tmp_path / "broken.json"
    broken_file.write_text(json.dumps(data))
    with pytest.raises(UserError):
        _run(broken_file, tmp_path / "refused", workers=2)
    assert alive_during_check[-1] == 2 and multiprocessing.active_children() == []
