"""What a typed goal resolved to, said under the Goal box: "the couch -> sofa, 2 in this home".

The resolver (scenes/goals.py) decides; this only words its answer. A typed text that silently
became another word ("the couch" -> "sofa") left a first-time user unsure what the agent now looks
for, and how many objects would count."""

from __future__ import annotations

from vlmnav_app.scenes.goals import Resolution, goal_instances, object_choices
from vlmnav_app.web.safe_text import Markdown, markdown


def goal_feedback_markdown(scene, text: str, resolution: Resolution) -> Markdown:
    typed = " ".join(str(text).split())
    if not resolution.located:
        return markdown("**{typed}** -> not found in this home (pick an object below)", typed=typed)
    goal = resolution.goal
    found = goal_instances(scene, goal)
    if goal.kind == "object":
        count = len(found)
        which = "any of them counts" if count > 1 else "it is the goal"
        return markdown("**{typed}** -> **{category}**, {count} in this home ({which})",
                        typed=typed, category=goal.label().replace("_", " "), count=count, which=which)
    # A description names one object: say which, as the object picker words it (no id).
    names = {obj.id: label for label, obj in object_choices(scene).items()}
    which = names.get(found[0].id, "one object") if found else "one object"
    return markdown("**{typed}** -> the **{which}** (only this one counts)", typed=typed, which=which)
