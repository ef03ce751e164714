"""Termination conditions: the paper's Table 2, plus the time limit and numerical failure.

Each is a named predicate of a StepContext.  ``time_limit`` is a truncation (not a failure); the
others are failures.  ``compute`` returns the per-cause flags and the combined ``done``.
"""

from __future__ import annotations

import jax.numpy as jnp

from crane_mjx.sim.config import TerminationConfig
from crane_mjx.sim.context import StepContext


def reference_out_of_range(ctx: StepContext, cfg: TerminationConfig):
    """||p^ref_m - p^tcp|| > d_max."""
    return jnp.linalg.norm(ctx.ref - ctx.tcp) > cfg.max_reference_distance


def tube_violations(ctx: StepContext, cfg: TerminationConfig):
    """sum_j 1(delta_tube_j < 0) >= n."""
    return ctx.tube_violations >= cfg.max_tube_violations


def swing_misalignment(ctx: StepContext, cfg: TerminationConfig):
    """Angle of p^d - p^tcp to gravity > theta_max."""
    return ctx.swing > cfg.max_swing


def physics_unstable(qpos, qvel, qacc_warmstart, cfg: TerminationConfig):
    """NaN or inf anywhere in the physics state (positions, velocities, the solver's warm start), or a
    |velocity| beyond ``max_joint_speed``.  The finiteness tests are needed beside the limit because a NaN
    fails every comparison (``|NaN| > limit`` is false): the limit alone lets a NaN velocity through."""
    finite = jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel)) & jnp.all(jnp.isfinite(qacc_warmstart))
    return jnp.logical_or(~finite, jnp.any(jnp.abs(qvel) > cfg.max_joint_speed))


def unstable(ctx: StepContext, cfg: TerminationConfig):
    """The physics state of this step was unstable (``physics_unstable``; the env kept the previous one)."""
    return ctx.unstable


def time_limit(ctx: StepContext, cfg: TerminationConfig):
    return ctx.step >= cfg.episode_steps


TERMS = {
    "reference_out_of_range": reference_out_of_range,
    "tube_violations": tube_violations,
    "swing_misalignment": swing_misalignment,
    "unstable": unstable,
    "time_limit": time_limit,
}
FAILURES = ("reference_out_of_range", "tube_violations", "swing_misalignment", "unstable")


def compute(ctx: StepContext, cfg: TerminationConfig):
    """({cause: bool}, done)."""
    flags = {name: fn(ctx, cfg) for name, fn in TERMS.items()}
    done = jnp.any(jnp.stack(list(flags.values())))
    return flags, done
