import numpy as np

from vlmnav_app.method import prompts
from vlmnav_app.types import Goal

SOFA = Goal(kind="object", category="sofa")
DESCRIBED = Goal(kind="description", text="the blue armchair next to the window")
PICTURED = Goal(kind="image", image=np.zeros((8, 8, 3), np.uint8), instance_id="chair_2")


def test_system_prompt_names_the_embodiment():
    assert "embodied robotic assistant" in prompts.SYSTEM and "RGB image sensor" in prompts.SYSTEM
    assert "cannot move through closed doors" in prompts.SYSTEM


def test_action_prompt_states_the_exact_valid_numbers():
    text = prompts.action_prompt(SOFA, [1, 2, 3], turn_around=True)
    assert "Valid actions: 0, 1, 2, 3." in text
    assert "There are 3 red arrows" in text and "TURNS YOU AROUND" in text
    assert "the nearest SOFA" in text
    assert "describe what you see" in text and "{'action': <action_number>}" in text
    assert text.index("describe") < text.index("general direction") < text.index("return it")
    without = prompts.action_prompt(SOFA, [1, 2], turn_around=False)
    assert "Valid actions: 1, 2." in without and "TURN" not in without
    stuck = prompts.action_prompt(SOFA, [], turn_around=True)
    assert "Valid actions: 0." in stuck and "No arrows" in stuck
    short = prompts.action_prompt(SOFA, [1], turn_around=False, chain_of_thought=False)
    assert "Answer only" in short and "describe" not in short


def test_goal_variants():
    assert 'described as follows: "the blue armchair next to the window"' in prompts.action_prompt(DESCRIBED, [1], False)
    layout = prompts.ImageLayout(goal_image=True)
    text = prompts.action_prompt(PICTURED, [1], False, layout=layout)
    assert "goal image (image 2)" in text and "(image 1)" in text
    assert "chair_2" not in text  # privileged ids never reach a prompt


def test_stop_prompt_asks_for_done_and_describing_first():
    text = prompts.stop_prompt(SOFA)
    assert "VERY CLOSE to a SOFA" in text and "{'done': <1 or 0>}" in text
    assert text.index("tell me what you see") < text.index("return 1")
    assert "goal image (image 2)" in prompts.stop_prompt(PICTURED)


def test_prompt_only_options_in_text():
    options = [
        prompts.text_option(0, 3.14, 0.0, turn_around=True),
        prompts.text_option(1, 0.8796, 1.7),
        prompts.text_option(2, 0.0, 1.7),
        prompts.text_option(3, -0.8796, 1.7),
    ]
    assert options == [
        "0: turn around (180 degrees in place)",
        "1: turn left about 50 degrees, then move forward 1.7 m",
        "2: move forward 1.7 m",
        "3: turn right about 50 degrees, then move forward 1.7 m",
    ]
    text = prompts.text_actions_prompt(SOFA, options, [0, 1, 2, 3])
    assert "Valid actions: 0, 1, 2, 3." in text and "2: move forward 1.7 m" in text


def test_pivot_prompt():
    text = prompts.pivot_prompt(SOFA, [1, 2, 3, 4, 5, 6, 7, 8], 4)
    assert "8 numbered circles" in text and "exactly 4 different labels from: 1, 2, 3, 4, 5, 6, 7, 8" in text
    assert "{'points': [<label>, ...]}" in text


def test_history_text():
    assert prompts.history_text([]) == ""
    text = prompts.history_text([prompts.describe_action(2, 0.2, 1.2), prompts.describe_action(0, 3.14, 0.0, turn_around=True)])
    assert "Images 1-2 are your 2 most recent views" in text
    assert "image 1 (2 steps ago): action 2 (turned 11 degrees left, moved 1.2 m)" in text
    assert "image 2 (1 step ago): action 0 (turned around)" in text
