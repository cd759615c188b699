import math

import numpy as np

from vlmnav_app.method.explored_map import EXPLORED, SEEN, ExploredMap
from vlmnav_app.method.settings import MapSettings
from vlmnav_app.types import Pose2D

THETAS = np.radians(np.linspace(-80, 80, 49))


def painted(pose, r=3.0, settings=MapSettings()):
    m = ExploredMap(settings)
    patch = m.paint(pose, THETAS, np.full(len(THETAS), r))
    m.apply(patch)
    return m


def test_rays_paint_explored_to_min_of_0_8_r_and_1_7_m():
    m = painted(Pose2D(0, 0, 0), r=3.0)
    assert m.explored(np.array([[1.5, 0.0]]))[0]
    assert not m.explored(np.array([[2.1, 0.0]]))[0]  # beyond 1.7 m + brush/2
    short = painted(Pose2D(0, 0, 0), r=1.0)
    assert short.explored(np.array([[0.75, 0.0]]))[0]
    assert not short.explored(np.array([[1.2, 0.0]]))[0]  # 0.8 r = 0.8 m, + 0.3 m brush
    assert not m.explored(np.array([[-1.0, 0.0]]))[0]  # behind the agent


def test_brush_is_0_6_m_wide():
    m = ExploredMap()
    m.apply(m.paint(Pose2D(0, 0, 0), [0.0], [3.0]))
    assert m.explored(np.array([[1.0, 0.28], [1.0, -0.28]])).all()
    assert not m.explored(np.array([[1.0, 0.33], [1.0, -0.33]])).any()


def test_seen_layer_reaches_r_minus_half_a_metre():
    m = painted(Pose2D(0, 0, 0), r=3.0)  # explored to 1.7 m, seen to 2.5 m (+ 0.3 m brush)
    flags = m.flags_at(np.array([[2.3, 0.0], [2.9, 0.0]]))
    assert flags[0] & SEEN and not flags[0] & EXPLORED
    assert not flags[1] & SEEN


def test_map_grows_far_from_the_origin_without_overflow_or_wrap():
    m = ExploredMap()
    far = [Pose2D(0, 0, 0), Pose2D(5000.0, -7000.0, 1.0), Pose2D(-123456.0, 98765.0, -2.0)]
    for pose in far:
        m.apply(m.paint(pose, THETAS, np.full(len(THETAS), 3.0)))
    for pose in far:
        ahead = np.array([[pose.x + math.cos(pose.yaw), pose.y + math.sin(pose.yaw)]])
        assert m.explored(ahead)[0]
    # A wrapping array would mark the same cell modulo its size elsewhere: nothing near the
    # origin's mirror images is painted.
    assert not m.explored(np.array([[5000.0 - 2.56 * 1000, -7000.0 + 1.0]]))[0]
    assert m.tile_count < 3 * 12
    assert 3 * 4.0 < m.explored_area_m2() < 3 * 8.0  # ~160 deg fans of ~2 m radius
    x0, y0, x1, y1 = m.bounds()
    assert x0 <= -123456.0 and x1 >= 5000.0 and y0 <= -7000.0 and y1 >= 98765.0


def test_paint_is_pure_until_applied():
    m = ExploredMap()
    patch = m.paint(Pose2D(0, 0, 0), THETAS, np.full(len(THETAS), 3.0))
    point = np.array([[1.0, 0.0]])
    assert not m.explored(point)[0]
    assert m.explored(point, patch)[0]
    m.apply(patch)
    assert m.explored(point)[0]


def test_exploration_probe_counts_8_samples():
    m = painted(Pose2D(0, 0, 0), r=1.5)
    probe = m.probe_points(Pose2D(0, 0, 0), 0.0, 1.5)
    assert probe.shape == (8, 2)
    assert np.allclose(probe.mean(axis=0), [1.2, 0.0])
    assert not m.is_unexplored(Pose2D(0, 0, 0), 0.0, 1.5)  # probe at 1.2 m: painted
    assert m.is_unexplored(Pose2D(0, 0, 0), 0.0, 3.0)  # probe at 2.4 m: beyond the paint
    assert m.is_unexplored(Pose2D(0, 0, 0), math.pi, 1.5)  # behind: never painted


def test_render_draws_explored_agent_and_candidates():
    m = painted(Pose2D(2.0, 1.0, 0.0), r=3.0)
    image = m.render((2.0, 1.0), 6.0, 300, pose=Pose2D(2.0, 1.0, 0.0), path=[(0.0, 1.0), (2.0, 1.0)], candidates=[(1, 3.5, 1.0)])
    assert image.shape == (300, 300, 3) and image.dtype == np.uint8
    # ahead of the agent (+x, to the right in the image) is grey; behind-far is black
    assert tuple(image[140, 190]) == (150, 150, 150)
    assert tuple(image[150, 10]) == (0, 0, 0)
    empty = ExploredMap().render((0.0, 0.0), 4.0, 100)
    assert not empty.any()


def test_copy_from_copies_cells_and_leaves_the_source_alone():
    source = painted(Pose2D(0, 0, 0), r=3.0)
    copy = ExploredMap()
    copy.copy_from(source)
    pose = Pose2D(0, 0, 0)
    assert copy.is_unexplored(pose, 0.0, 1.0) == source.is_unexplored(pose, 0.0, 1.0) is False
    copy.apply(copy.paint(Pose2D(5, 5, 0), [0.0], [3.0]))  # painting the copy...
    assert source.is_unexplored(Pose2D(5, 5, 0), 0.0, 1.0) and not copy.is_unexplored(Pose2D(5, 5, 0), 0.0, 1.0)


def _coloured_then_shrunk(turned: np.ndarray, pixels: int) -> np.ndarray:
    """The reference: every cell coloured (explored grey over seen green over black), then the
    window shrunk or grown by cv2's INTER_AREA."""
    import cv2

    image = np.zeros((*turned.shape, 3), np.uint8)
    image[(turned & SEEN) > 0] = (40, 140, 60)
    image[(turned & EXPLORED) > 0] = (150, 150, 150)
    return cv2.resize(image, (pixels, pixels), interpolation=cv2.INTER_AREA)


def test_a_window_of_twice_the_pixels_is_coloured_as_if_every_cell_were():
    """The default window (800 cells into 400 pixels) is coloured a 2x2 block at a time from a
    table: the same pixels as colouring all 640,000 cells and shrinking them, for every flag
    byte and every block of them; other sizes too."""
    from vlmnav_app.method.explored_map import coloured

    rng = np.random.default_rng(4)
    windows = [
        (rng.integers(0, 256, (800, 800), dtype=np.uint8), 400),  # every byte, bits beyond the colours' too
        (rng.integers(0, 4, (800, 800), dtype=np.uint8), 400),
        (np.kron(rng.integers(0, 4, (40, 40), dtype=np.uint8), np.ones((20, 20), np.uint8)), 400),  # regions
        (np.tile(np.arange(256, dtype=np.uint8).reshape(16, 16), (2, 2)), 16),  # 32 cells into 16 pixels
        (rng.integers(0, 4, (800, 800), dtype=np.uint8), 300),  # not twice: coloured, then shrunk
        (rng.integers(0, 4, (160, 160), dtype=np.uint8), 400),  # grown
    ]
    for turned, pixels in windows:
        assert np.array_equal(coloured(turned, pixels), _coloured_then_shrunk(turned, pixels))
    codes = {int(c) for c in np.unique(windows[1][0][0::2, 0::2] | (windows[1][0][0::2, 1::2] << 2)
                                       | (windows[1][0][1::2, 0::2] << 4) | (windows[1][0][1::2, 1::2] << 6))}
    assert len(codes) == 256  # every block the table holds was compared


def test_the_default_map_render_is_the_cells_coloured_and_shrunk():
    import cv2

    m = painted(Pose2D(2.0, 1.0, 0.3), r=3.0)
    patch = m.paint(Pose2D(2.5, 1.2, 1.0), THETAS, np.full(len(THETAS), 2.0))
    image = m.render((2.2, 1.1), 8.0, 400, patch=patch)
    n = 800
    i0, j0 = math.floor((2.2 - 4.0) / m.cell), math.floor((1.1 - 4.0) / m.cell)
    turned = cv2.flip(cv2.transpose(m.window(i0, j0, n, n, patch)), 0)
    assert turned.any() and np.array_equal(image, _coloured_then_shrunk(turned, 400))


def test_the_probes_of_all_directions_at_once_are_the_probe_points_bit_for_bit():
    rng = np.random.default_rng(4)
    explored_map = ExploredMap()
    for _ in range(20):
        pose = Pose2D(*rng.uniform(-9, 9, 2), float(rng.uniform(-np.pi, np.pi)))
        thetas, r = rng.uniform(-1.5, 1.5, 30), rng.uniform(0.0, 4.0, 30)
        expected = np.stack([explored_map.probe_points(pose, float(t), float(d)) for t, d in zip(thetas, r)])
        assert np.array_equal(explored_map._probes(pose, thetas, r), expected)
    assert explored_map._probes(Pose2D(0, 0, 0), [], []).shape == (0, 8, 2)
