"""The Goal tab's line under the box says what a typed goal resolved to, in words that fit the
count: one object is the goal; of several, any counts."""

from collections import Counter

from vlmnav_app.console.goal_feedback import goal_feedback_markdown
from vlmnav_app.scenes.catalog import load_named
from vlmnav_app.scenes.goals import resolve_goal


def feedback(scene, text: str) -> str:
    return str(goal_feedback_markdown(scene, text, resolve_goal(scene, text)))


def test_one_object_is_the_goal_several_any_counts():
    scene = load_named("compact_flat")
    counts = Counter(obj.category for obj in scene.objects)
    single = next(c for c, n in counts.items() if n == 1 and c == "sofa")
    several = next(c for c, n in counts.items() if n > 1)
    one = feedback(scene, "the couch")
    assert f"**{single}**, 1 in this home (it is the goal)" in one and "any of them" not in one
    many = feedback(scene, several)
    assert f"{counts[several]} in this home (any of them counts)" in many
    assert "not found in this home" in feedback(scene, "a grand piano")
