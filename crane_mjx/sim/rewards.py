"""The paper's seven reward terms (section 3.2.2 B), each a small named function of a StepContext,
and one of ours (``cross_track``, off by default: ``RewardConfig`` says why it exists and why it is off).

R_k = sum_i c_i r_i with the weights c_i of ``RewardConfig`` (names as in the paper).
"""

from __future__ import annotations

import jax.numpy as jnp

from crane_mjx.sim.config import RewardConfig, TerminationConfig
from crane_mjx.sim.context import StepContext
from crane_mjx.sim.trajectory import within_segment


def target_distance(ctx: StepContext):
    """d_{m,k} = ||p^ref_m - p^tcp_k||."""
    return jnp.linalg.norm(ctx.ref - ctx.tcp)


def target_coarse(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """-(1/sigma) max(0, d - sigma): linear pull when far from the control point."""
    return -jnp.maximum(0.0, target_distance(ctx) - cfg.sigma) / cfg.sigma


def target_fine(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """1 - tanh(d / sigma): sharp reward near the control point."""
    return 1.0 - jnp.tanh(target_distance(ctx) / cfg.sigma)


def cross_track(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """Ours: 1 - tanh(e_perp / sigma_cross), e_perp = TCP distance to the line of the active segment.

    Unlike the target terms it does not reward closing on the control point along the path."""
    return 1.0 - jnp.tanh(ctx.tracking_error / cfg.sigma_cross)


def tube(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """1 if the TCP is inside the tube and between the active segment's end planes."""
    inside = jnp.logical_and(ctx.tube_delta >= 0.0, within_segment(ctx.tcp, ctx.ref_prev, ctx.ref))
    return inside.astype(jnp.float32)


def progress(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """m / M: share of the control points reached."""
    return ctx.reached.astype(jnp.float32) / ctx.num_points


def oscillation(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """1 - tanh((theta - theta_max) / theta_max), theta = angle of p^d - p^tcp to gravity."""
    th_max = term.max_swing
    return 1.0 - jnp.tanh((ctx.swing - th_max) / th_max)


def lifting(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """1 if z^c > z_min."""
    return (ctx.container_height > cfg.lift_height_min).astype(jnp.float32)


def smooth(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """-sum_i (a^res_i)^2."""
    return -jnp.sum(jnp.square(ctx.residual))


TERMS = {
    "target_coarse": target_coarse,
    "target_fine": target_fine,
    "cross_track": cross_track,
    "tube": tube,
    "progress": progress,
    "oscillation": oscillation,
    "lifting": lifting,
    "smooth": smooth,
}


def compute(ctx: StepContext, cfg: RewardConfig, term: TerminationConfig):
    """(total reward, {term name: unweighted value})."""
    values = {name: fn(ctx, cfg, term) for name, fn in TERMS.items()}
    total = sum(getattr(cfg, name) * value for name, value in values.items())
    return total, values
