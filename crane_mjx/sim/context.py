"""The quantities of one control step that rewards, terminations and metrics are computed from."""

from __future__ import annotations

import jax
from flax import struct


@struct.dataclass
class StepContext:
    tcp: jax.Array  # (3,) TCP position p^tcp
    hook: jax.Array  # (3,) discharge-unit point p^d (hook crook centre on the unit axis)
    ref: jax.Array  # (3,) active control point p^ref_m
    ref_prev: jax.Array  # (3,) previous control point p^ref_{m-1}
    reached: jax.Array  # () control points reached so far
    num_points: int  # M (static)
    tube_delta: jax.Array  # () delta_tube of the active segment
    tracking_error: jax.Array  # () distance of the TCP to the active segment's line
    swing: jax.Array  # () angle of p^d - p^tcp to gravity (rad)
    container_height: jax.Array  # () z^c: height of the container's lowest bottom corner (m)
    residual: jax.Array  # (7,) raw residual action a^res in [-1, 1]
    tube_violations: jax.Array  # () control steps with delta_tube < 0 so far
    step: jax.Array  # () control steps since reset (after this one)
    unstable: jax.Array  # () bool: NaN or runaway velocity in the physics state
