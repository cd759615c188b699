"""Item 10 of issue 11: the explored map the console shows fits the whole explored area and
path (it was an 8 m window around the agent, so the path ran off its edges), keeps north up
with a marker, and has a scale bar. Driven on a real episode (simulator, oracle)."""

from __future__ import annotations

import math

import numpy as np

from vlmnav_app.web.map_view import NICE_LENGTHS_M, MapViewSettings, fit_frame, scale_bar

PATH_BLUE = (60, 120, 255)
WHITE = (255, 255, 255)


def finished_episode(make_app):
    app = make_app(scene="compact_flat", seed=3)
    while not app.session.counters.done:
        app.session.auto_step()
    return app


def test_the_map_shows_the_whole_path_and_explored_area(make_app):
    app = finished_episode(make_app)
    path = np.array(app.session.agent.path)
    # The walk reaches farther from where it ended than a window around the agent shows.
    assert np.hypot(*(path - path[-1]).T).max() > 4.5
    image = app.session.view().map_image
    blue = np.all(image == PATH_BLUE, axis=2)
    explored = np.all(image == (150, 150, 150), axis=2)
    assert blue.sum() > 100 and explored.sum() > 1000
    border = 8
    for mask in (blue, explored):
        assert not mask[:border].any() and not mask[-border:].any()
        assert not mask[:, :border].any() and not mask[:, -border:].any()


def test_the_map_has_a_north_marker_and_a_scale_bar(make_app):
    app = finished_episode(make_app)
    image = app.session.view().map_image
    h, w = image.shape[:2]
    white = np.all(image == WHITE, axis=2)
    assert white[:70, w - 45:].sum() > 40, "an N and an arrow at the top right"
    rows = white[:40, : w // 2]
    runs = [longest_run(row) for row in rows]
    assert 0.05 * w <= max(runs) <= 0.3 * w, "a scale bar at the top left"


def test_the_scale_bar_is_a_nice_length_in_true_proportion():
    for size in (6.0, 9.3, 14.0, 30.0):
        metres, pixels = scale_bar(size, 512)
        assert metres in NICE_LENGTHS_M and metres <= size * MapViewSettings().scale_bar_fraction
        assert math.isclose(pixels, metres * 512 / size, abs_tol=0.5)


def test_the_frame_follows_the_agent_beyond_the_largest_size():
    settings = MapViewSettings()
    frame = fit_frame(np.array([(0.0, 0.0), (80.0, 0.0), (70.0, 2.0)]), settings)
    assert frame.size_m == settings.max_size_m and frame.center == (70.0, 2.0)
    small = fit_frame(np.array([(1.0, 1.0)]), settings)
    assert small.size_m == settings.min_size_m and small.center == (1.0, 1.0)


def longest_run(row: np.ndarray) -> int:
    best = current = 0
    for value in row:
        current = current + 1 if value else 0
        best = max(best, current)
    return best
