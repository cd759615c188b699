"""docs/METHOD.md's threshold: after one step's rays of length r, the probe at 0.8 r lies beyond
the painted stroke (1.7 m plus the 0.6 m brush's round end, 0.3 m) only for r > 2.5 m."""

from __future__ import annotations

import numpy as np
import pytest

from vlmnav_app.method.explored_map import ExploredMap
from vlmnav_app.types import Pose2D

POSE = Pose2D(0.0, 0.0, 0.0)


def unexplored_after_one_step(r: float) -> bool:
    explored = ExploredMap()
    thetas = np.linspace(-1.1, 1.1, 61)  # one step's fan of rays, all of length r
    explored.apply(explored.paint(POSE, thetas, np.full_like(thetas, r)))
    return explored.is_unexplored(POSE, 0.0, r)


@pytest.mark.parametrize("r, unexplored", [(2.1, False), (2.3, False), (2.5, False), (2.51, True), (2.8, True)])
def test_only_directions_longer_than_2_5_m_can_be_unexplored(r, unexplored):
    assert unexplored_after_one_step(r) is unexplored
