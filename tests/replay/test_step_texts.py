"""Who chose a replayed step, in the words of the run's backend, whichever front end wrote it:
an `episode` run stores the backend's label ("oracle (privileged, not a VLM)"), an eval run its
registry name ("oracle"); both are the oracle, not "the VLM" (the GIF of an `episode` run said
"STOP by the VLM")."""

import pytest

from vlmnav_app.replay.export_html import episode_payload
from vlmnav_app.replay.reader import open_run
from vlmnav_app.replay.texts import caption, chosen_text, model_words
from vlmnav_app.runner import run_episode
from vlmnav_app.core.build import build_episode, resolve_scene
from vlmnav_app.core.settings import EpisodeSettings
from vlmnav_app.scenes.goals import resolve_goal


@pytest.mark.parametrize("backend, words", [
    ("oracle", "the oracle"), ("oracle (privileged, not a VLM)", "the oracle"),
    ("gemini", "the VLM"), ("gemini (gemini-flash-latest)", "the VLM"),
    ("random policy (not a VLM)", "the VLM"), ("", "the VLM"), ("oracle-ish thing", "the VLM"),
])
def test_model_words_by_name_or_label(backend, words):
    assert model_words(backend) == words


def test_an_episode_runs_captions_name_the_oracle(tmp_path):
    scene = resolve_scene("compact_flat")
    parts = build_episode(EpisodeSettings(vlm="oracle", max_steps=6), scene, seed=0)
    try:
        run_episode(parts.env, parts.agent, parts.backend, resolve_goal(scene, "sofa").goal, max_steps=6,
                    out_dir=str(tmp_path / "run"), metadata={"scene": scene.name, "method": "vlmnav", "vlm": "oracle"})
    finally:
        parts.close()
    episode = open_run(tmp_path / "run").episodes[0]
    assert "oracle" in episode.backend
    texts = [caption(episode, i) for i in range(len(episode.steps))]
    assert all("by the oracle" in t and "by the VLM" not in t for t in texts), texts
    assert chosen_text({"executed": {"chooser": "vlm", "number": 2}}, episode.backend) == "action 2 by the oracle"
    run = open_run(tmp_path / "run")  # the HTML page's texts (it called step_texts without the backend)
    page = [step["chosen"] for step in episode_payload(run, run.episodes[0])["steps"]]
    assert page and all(c.endswith("by the oracle") for c in page), page
