"""Reference trajectory, tube delta and switching rule."""

import jax.numpy as jnp
import numpy as np
import pytest

from crane_mjx.sim import trajectory as tr
from crane_mjx.sim.config import TaskConfig


def test_tube_delta_sign():
    p1, p2, r = jnp.zeros(3), jnp.array([1.0, 0.0, 0.0]), 0.2
    assert float(tr.tube_delta(jnp.array([0.5, 0.05, 0.0]), p1, p2, r)) == pytest.approx(0.15, abs=1e-6)
    assert float(tr.tube_delta(jnp.array([0.5, 0.0, 0.0]), p1, p2, r)) == pytest.approx(0.2, abs=1e-6)
    assert float(tr.tube_delta(jnp.array([0.5, 0.0, 0.25]), p1, p2, r)) == pytest.approx(-0.05, abs=1e-6)
    # clipped at -r/2 far outside
    assert float(tr.tube_delta(jnp.array([0.5, 3.0, 0.0]), p1, p2, r)) == pytest.approx(-0.1, abs=1e-6)
    # exactly on the tube wall
    assert float(tr.tube_delta(jnp.array([0.3, 0.0, 0.2]), p1, p2, r)) == pytest.approx(0.0, abs=1e-6)


def test_distance_to_line_is_perpendicular():
    d = tr.distance_to_line(jnp.array([3.0, 4.0, 7.0]), jnp.zeros(3), jnp.array([0.0, 0.0, 2.0]))
    assert float(d) == pytest.approx(5.0, rel=1e-6)


def test_within_segment():
    p1, p2 = jnp.zeros(3), jnp.array([0.0, 1.0, 0.0])
    assert bool(tr.within_segment(jnp.array([0.3, 0.5, 0.0]), p1, p2))
    assert not bool(tr.within_segment(jnp.array([0.0, -0.1, 0.0]), p1, p2))
    assert not bool(tr.within_segment(jnp.array([0.0, 1.1, 0.0]), p1, p2))


def test_reference_segments():
    task = TaskConfig()
    c_pos, yaw = jnp.array([1.0, 6.0, 0.0]), jnp.pi / 2 + 0.2
    b0, b1, c1 = tr.segment_endpoints(c_pos, yaw, 1.8, 1.65, task)
    p0 = b0 + jnp.array([0.3, -0.2, 1.8])
    points, seg = tr.build_reference(p0, b0, b1, c1, task)
    n_a, n_b, n_c = task.points_per_segment
    assert points.shape == (1 + n_a + n_b + n_c, 3)
    np.testing.assert_allclose(points[0], p0)
    np.testing.assert_allclose(points[n_a], b0, atol=1e-5)
    np.testing.assert_allclose(points[n_a + n_b], b1, atol=1e-5)
    np.testing.assert_allclose(points[-1], c1, atol=1e-5)
    assert np.all(np.asarray(seg[1 : n_a + 1]) == tr.SEGMENT_A)
    assert np.all(np.asarray(seg[n_a + 1 : n_a + n_b + 1]) == tr.SEGMENT_B)
    assert np.all(np.asarray(seg[n_a + n_b + 1 :]) == tr.SEGMENT_C)
    # B is horizontal along the container's x axis (insertion), C is vertical
    b_dir = np.asarray(b1 - b0) / np.linalg.norm(b1 - b0)
    np.testing.assert_allclose(b_dir, [np.cos(yaw), np.sin(yaw), 0.0], atol=1e-6)
    assert float(jnp.linalg.norm(b1 - b0)) == pytest.approx(task.insertion_end_x - task.insertion_start_x)
    np.testing.assert_allclose(np.asarray(c1 - b1), [0, 0, task.lift_height], atol=1e-6)
    # B-start height: hook tips at hook_height_above_roof over the roof
    assert float(b0[2]) == pytest.approx(1.8 + task.hook_height_above_roof + 1.65)
    # A ends coming straight down: the last approach_descent metres are (nearly) vertical
    last = np.asarray(points[n_a - 3 : n_a + 1])
    steps = np.diff(last, axis=0)
    assert np.all(np.linalg.norm(steps[:, :2], axis=1) < 0.25 * np.abs(steps[:, 2]))
    # A points equally spaced by arc length
    spacing = np.linalg.norm(np.diff(np.asarray(points[: n_a + 1]), axis=0), axis=1)
    assert spacing.std() / spacing.mean() < 0.05


def test_switching_rule():
    points = jnp.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    seg = jnp.zeros(4, jnp.int32)
    radius = (0.1, 0.1, 0.1)
    # far before the active point (index 1): stays
    assert int(tr.advance(jnp.int32(0), jnp.array([0.5, 0.0, 0.0]), points, seg, radius)) == 0
    # within the radius: advances by exactly one
    assert int(tr.advance(jnp.int32(0), jnp.array([0.95, 0.0, 0.0]), points, seg, radius)) == 1
    # passed beside the point (0.5 m off the line, beyond its normal plane): advances
    assert int(tr.advance(jnp.int32(0), jnp.array([1.05, 0.5, 0.0]), points, seg, radius)) == 1
    # at the last point: saturates at M
    assert int(tr.advance(jnp.int32(3), jnp.array([3.0, 0.0, 0.0]), points, seg, radius)) == 3
    assert int(tr.active_index(jnp.int32(3), 3)) == 3


def test_reference_velocity_zero_when_done():
    points = jnp.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]])
    seg = jnp.zeros(3, jnp.int32)
    v = tr.reference_velocity(points, seg, jnp.int32(2), jnp.int32(1), (0.5, 0.1, 0.1))
    np.testing.assert_allclose(v, [0.5, 0, 0], atol=1e-7)
    v = tr.reference_velocity(points, seg, jnp.int32(2), jnp.int32(2), (0.5, 0.1, 0.1))
    np.testing.assert_allclose(v, 0.0)


def test_quaternion_yaw_of_a_rotation_about_z_in_jax_and_in_floats():
    import math

    from crane_mjx.sim.trajectory import quaternion_yaw

    for yaw in (-3.0, -0.4, 0.0, 0.7, 3.1):
        quat = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        assert quaternion_yaw(quat, math.atan2) == pytest.approx(yaw, abs=1e-12)
        assert float(quaternion_yaw(jnp.asarray(quat))) == pytest.approx(yaw, abs=1e-6)
