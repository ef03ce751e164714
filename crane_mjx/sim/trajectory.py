"""Reference TCP trajectory: segments A (approach), B (horizontal insertion), C (lift).

Geometry (container frame: origin at the bottom-face centre, x = insertion direction):
  the hook crook centre must travel along x from ``insertion_start_x`` to ``insertion_end_x`` at
  ``hook_height_above_roof`` over the roof, i.e. the hook tips slide under the ring bars; the TCP
  reference is that path shifted up by the unit's hook depth (unit hanging straight down).

  A: cubic Bezier from the initial TCP to the B start whose last ``approach_descent`` metres come
     straight down (the hooks drop beside the rings, not onto them).
  B: straight line along the container's x axis.
  C: straight vertical line of ``lift_height``.

Each segment is resampled uniformly by arc length into ``points_per_segment`` control points;
``points[0]`` is the initial TCP, ``points[1:]`` the M control points.

Switching rule (docs/task.md): the active control point is
``active = min(reached + 1, M)``; ``reached`` increases by one (at most one per control step) when the
TCP comes within the switch radius of the active point, or passes the plane through it normal to the
active segment (so a TCP that passes beside a point does not stall).  The reference therefore never runs
away from a lagging crane, and the progress term ``reached / M`` rewards moving along the path.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from crane_mjx.sim.config import TaskConfig

SEGMENT_A, SEGMENT_B, SEGMENT_C = 0, 1, 2


def quaternion_yaw(quat, atan2=jnp.arctan2):
    """Yaw (rad, about z) of a unit quaternion (w, x, y, z); ``atan2`` = ``math.atan2`` for plain floats."""
    w, x, y, z = quat
    return atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def yaw_matrix(yaw):
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return jnp.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def container_to_world(container_pos, container_yaw, local):
    return container_pos + yaw_matrix(container_yaw) @ local


def segment_endpoints(container_pos, container_yaw, roof_height, hook_depth, task: TaskConfig):
    """TCP reference at B start, B end and C end (world)."""
    z = roof_height + task.hook_height_above_roof + hook_depth
    b0 = container_to_world(container_pos, container_yaw, jnp.array([task.insertion_start_x, 0.0, z]))
    b1 = container_to_world(container_pos, container_yaw, jnp.array([task.insertion_end_x, 0.0, z]))
    c1 = b1 + jnp.array([0.0, 0.0, task.lift_height])
    return b0, b1, c1


def _resample(dense, n):
    """n points uniformly spaced by arc length along a dense polyline, excluding its first point."""
    seg = jnp.linalg.norm(jnp.diff(dense, axis=0), axis=1)
    s = jnp.concatenate([jnp.zeros(1), jnp.cumsum(seg)])
    targets = s[-1] * jnp.arange(1, n + 1) / n
    return jnp.stack([jnp.interp(targets, s, dense[:, k]) for k in range(3)], axis=1)


def approach_curve(p0, b0, descent, samples=256):
    """Cubic Bezier p0 -> b0 whose end tangent is vertical over the last ``descent`` metres."""
    top = b0 + jnp.array([0.0, 0.0, descent])
    c1 = p0 + 0.5 * (top - p0) * jnp.array([1.0, 1.0, 0.0])  # leave horizontally first
    c2 = top
    t = jnp.linspace(0.0, 1.0, samples)[:, None]
    return (1 - t) ** 3 * p0 + 3 * (1 - t) ** 2 * t * c1 + 3 * (1 - t) * t**2 * c2 + t**3 * b0


def build_reference(p0, b0, b1, c1, task: TaskConfig):
    """Control points (M + 1, 3) with points[0] = p0, and the segment id of each point (M + 1,)."""
    n_a, n_b, n_c = task.points_per_segment
    a_pts = _resample(approach_curve(p0, b0, task.approach_descent), n_a)
    lin = lambda p, q, n: p + (q - p) * (jnp.arange(1, n + 1) / n)[:, None]  # noqa: E731
    points = jnp.concatenate([p0[None], a_pts, lin(b0, b1, n_b), lin(b1, c1, n_c)], axis=0)
    seg = jnp.concatenate(
        [
            jnp.zeros(1 + n_a, jnp.int32),
            jnp.full(n_b, SEGMENT_B, jnp.int32),
            jnp.full(n_c, SEGMENT_C, jnp.int32),
        ]
    )
    return points, seg


def active_index(reached, num_points):
    return jnp.minimum(reached + 1, num_points)


def distance_to_line(p, p1, p2):
    """||(p - p1) x (p2 - p1)|| / ||p2 - p1||: distance of p to the line through p1, p2."""
    d = p2 - p1
    return jnp.linalg.norm(jnp.cross(p - p1, d)) / (jnp.linalg.norm(d) + 1e-9)


def tube_delta(p, p1, p2, radius):
    """delta_tube = max(-r/2, r - dist(p, line p1 p2)); > 0 inside the tube (paper, eq. 11)."""
    return jnp.maximum(-0.5 * radius, radius - distance_to_line(p, p1, p2))


def within_segment(p, p1, p2):
    """(p - p1).(p2 - p1) >= 0 and (p - p2).(p2 - p1) <= 0: p lies between the two end planes."""
    d = p2 - p1
    return jnp.logical_and(jnp.dot(p - p1, d) >= 0.0, jnp.dot(p - p2, d) <= 0.0)


def advance(reached, tcp, points, seg_ids, switch_radius):
    """Switching: reached += 1 when the TCP is within the active segment's switch radius of the
    active point, or has passed the plane through it normal to the active segment."""
    num = points.shape[0] - 1
    active = active_index(reached, num)
    radius = jnp.asarray(switch_radius)[seg_ids[active]]
    target = points[active]
    close = jnp.linalg.norm(target - tcp) < radius
    passed = jnp.dot(tcp - target, target - points[active - 1]) >= 0.0
    return jnp.where(jnp.logical_and(close | passed, reached < num), reached + 1, reached)


def segment_direction(points, active):
    """Unit tangent of the active segment points[active - 1] -> points[active]."""
    d = points[active] - points[active - 1]
    return d / (jnp.linalg.norm(d) + 1e-9)


def reference_velocity(points, seg_ids, active, reached, speeds):
    """Feed-forward v_ref: segment speed along the active segment; zero once the path is done."""
    num = points.shape[0] - 1
    v = jnp.asarray(speeds)[seg_ids[active]] * segment_direction(points, active)
    return jnp.where(reached >= num, jnp.zeros(3), v)


def sample_container_pose(key, task: TaskConfig, side_sign):
    """Container bottom-centre position (z = 0, on the ground) and yaw for a side (+1 left, -1 right).

    The insertion direction (container +x) points away from the truck (world +y on the left), plus a
    uniform yaw perturbation.
    """
    kx, ky, kyaw = jax.random.split(key, 3)
    x = jax.random.uniform(kx, minval=task.container_x[0], maxval=task.container_x[1])
    y = side_sign * jax.random.uniform(ky, minval=task.container_y[0], maxval=task.container_y[1])
    yaw = side_sign * jnp.pi / 2 + jax.random.uniform(kyaw, minval=task.container_yaw[0], maxval=task.container_yaw[1])
    return jnp.array([x, y, 0.0]), yaw
