"""habitat_frame: habitat's Y-up frame (agent forward -Z) <-> the simulator's Z-up frame (yaw 0 = +X).

The expected values are worked out by hand from the conventions (glTF/habitat: Y up, -Z forward
at identity; pybullet: Z up, counter-clockwise yaw from +X), not from the module itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from vlmnav_app.scenes import habitat_frame as hf


def _quat_about_y(phi: float) -> list[float]:
    """A rotation by phi about +Y, written out: [x, y, z, w] = [0, sin(phi/2), 0, cos(phi/2)]."""
    return [0.0, math.sin(phi / 2), 0.0, math.cos(phi / 2)]


def test_positions_map_up_to_up_and_minus_z_to_plus_y():
    # habitat +Y (up) is sim +Z; habitat -Z is sim +Y; X is shared.
    assert hf.position_to_sim([0.0, 1.0, 0.0]) == (0.0, 0.0, 1.0)
    assert hf.position_to_sim([0.0, 0.0, -1.0]) == (0.0, 1.0, 0.0)
    assert hf.position_to_sim([2.5, 0.1, 3.0]) == (2.5, -3.0, 0.1)
    assert hf.position_to_habitat((2.5, -3.0, 0.1)) == (2.5, 0.1, 3.0)


def test_position_round_trip_and_matrix_agree():
    rng = np.random.default_rng(3)
    for point in rng.uniform(-20, 20, size=(50, 3)):
        back = hf.position_to_habitat(hf.position_to_sim(point))
        assert np.allclose(back, point)
        assert np.allclose(hf.Y_UP_TO_Z_UP @ point, hf.position_to_sim(point))


def test_points_helpers_are_the_same_conversion_and_keep_handedness():
    points = np.array([[1.0, 2.0, 3.0], [-4.0, 0.5, 7.0]])
    sim = hf.points_to_sim(points)
    assert np.allclose(sim, [hf.position_to_sim(p) for p in points])
    assert np.allclose(hf.points_to_habitat(sim), points)
    # A proper rotation: triangles keep their winding (outward normals stay outward).
    assert np.isclose(np.linalg.det(hf.Y_UP_TO_Z_UP), 1.0)
    assert np.allclose(hf.Z_UP_TO_Y_UP @ hf.Y_UP_TO_Z_UP, np.eye(3))


def test_identity_rotation_looks_along_sim_plus_y():
    # habitat forward -Z at identity = sim +Y = yaw +pi/2.
    assert hf.yaw_to_sim([0.0, 0.0, 0.0, 1.0]) == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("phi, expected_yaw", [
    (math.pi / 2, math.pi),        # +90 deg about +Y turns -Z to -X: sim -X
    (-math.pi / 2, 0.0),           # -90 deg turns -Z to +X: sim +X
    (math.pi, -math.pi / 2),       # 180 deg: habitat +Z = sim -Y
])
def test_known_headings(phi, expected_yaw):
    yaw = hf.yaw_to_sim(_quat_about_y(phi))
    assert math.cos(yaw) == pytest.approx(math.cos(expected_yaw), abs=1e-9)
    assert math.sin(yaw) == pytest.approx(math.sin(expected_yaw), abs=1e-9)


def test_forward_vector_matches_the_converted_yaw():
    """Rotate habitat's forward (0, 0, -1) by the quaternion by hand (Rodrigues), convert the
    vector with position_to_sim, and compare with (cos yaw, sin yaw)."""
    rng = np.random.default_rng(7)
    for phi in rng.uniform(-math.pi, math.pi, size=40):
        c, s = math.cos(phi), math.sin(phi)
        rotation_y = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        forward = rotation_y @ np.array([0.0, 0.0, -1.0])
        fx, fy, _ = hf.position_to_sim(forward)
        yaw = hf.yaw_to_sim(_quat_about_y(phi))
        assert (math.cos(yaw), math.sin(yaw)) == pytest.approx((fx, fy), abs=1e-9)


def test_quaternion_yaw_round_trip_and_unnormalised_input():
    for yaw in np.linspace(-math.pi + 1e-3, math.pi, 37):
        quat = hf.yaw_to_habitat(float(yaw))
        assert np.isclose(np.linalg.norm(quat), 1.0)
        assert hf.yaw_to_sim(quat) == pytest.approx(float(yaw), abs=1e-9)
        assert hf.yaw_to_sim([3.0 * q for q in quat]) == pytest.approx(float(yaw), abs=1e-9)
    # q and -q are the same rotation.
    quat = hf.yaw_to_habitat(0.3)
    assert hf.yaw_to_sim([-q for q in quat]) == pytest.approx(0.3)


def test_a_small_tilt_keeps_the_heading():
    # A heading of +90 deg about Y, then a 5 deg roll about the agent's forward axis: still sim -X.
    heading = np.array(_quat_about_y(math.pi / 2))
    half = math.radians(5) / 2
    roll = np.array([0.0, 0.0, math.sin(half), math.cos(half)])  # about Z (local forward axis)
    x1, y1, z1, w1 = heading
    x2, y2, z2, w2 = roll
    product = [w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
               w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2]
    assert abs(abs(hf.yaw_to_sim(product)) - math.pi) < 1e-6


@pytest.mark.parametrize("bad", [[0, 0, 0, 0], [float("nan"), 0, 0, 1], [float("inf"), 0, 0, 1]])
def test_bad_quaternions_are_refused(bad):
    with pytest.raises(ValueError, match="not a rotation quaternion"):
        hf.yaw_to_sim(bad)


@pytest.mark.parametrize("tilt_deg", [-30.0, 0.0, 20.0])
def test_pitch_of_a_camera_rotation(tilt_deg):
    """A turn about +X by a tilts habitat's forward (0, 0, -1) to (0, sin a, -cos a): up for a > 0,
    so the camera looks a degrees above the horizon (pitch_down = -a); a heading first keeps it."""
    half = math.radians(tilt_deg) / 2
    about_x = [math.sin(half), 0.0, 0.0, math.cos(half)]
    assert hf.pitch_down_deg(about_x) == pytest.approx(-tilt_deg, abs=1e-9)
    hx, hy, hz, hw = _quat_about_y(1.1)
    ax, _, _, aw = about_x  # heading, then the tilt about the turned camera's own X axis
    product = [hw * ax + hx * aw, hy * aw, -hy * ax, hw * aw - hx * ax]
    assert hf.pitch_down_deg(product) == pytest.approx(-tilt_deg, abs=1e-9)
    assert hf.yaw_to_sim(product) == pytest.approx(1.1 + math.pi / 2, abs=1e-9)
