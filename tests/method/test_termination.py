import math

import pytest

from vlmnav_app.method.settings import StopSettings
from vlmnav_app.method.termination import StopTracker, confirmation_directions, confirmation_length


def test_two_consecutive_yes_stop():
    tracker = StopTracker(StopSettings())
    assert tracker.update(True) is False and tracker.confirming
    assert tracker.update(False) is False and not tracker.confirming
    assert tracker.update(None) is False  # invalid counts as no
    assert tracker.update(True) is False
    assert tracker.would_stop(True) and not tracker.would_stop(None)
    assert tracker.update(True) is True


def test_confirmation_moves():
    directions = confirmation_directions(math.radians(131), StopSettings())
    assert [round(math.degrees(d), 2) for d in directions] == [45.85, 11.46, -11.46, -45.85]
    s = StopSettings()
    assert confirmation_length(5.0, s, navigable=True, clip_fraction=2 / 3) == 1.5
    assert confirmation_length(0.6, s, navigable=True, clip_fraction=2 / 3) == pytest.approx(0.4)
    assert confirmation_length(0.3, s, navigable=True, clip_fraction=2 / 3) is None
    assert confirmation_length(float("nan"), s, navigable=True, clip_fraction=2 / 3) is None
    assert confirmation_length(0.3, s, navigable=False, clip_fraction=2 / 3) == 1.5
