"""Hand-written residual policies (no learning): diagnostics, and the bar a trained policy should reach.

``lift_bias(env, v)`` raises the TCP at ``v`` m/s wherever the residual acts (segment B by default):
in the paper's joint action space a = clip(J+(q) [0, 0, v] / scale, -1, 1), with q the newest joint
positions of the observation; with ``residual.space = 'tcp'`` simply a = (0, 0, v / tcp_scale_z).
experiments/diagnostics/lift_bias_residual.txt: v = 0.03 m/s lifts the full system's success on the
study's 300 episodes from 79.0 % to 99.7 %.
"""

from __future__ import annotations

import jax.numpy as jnp

from crane_mjx.sim.model import tcp_jacobian
from crane_mjx.sim.observations import LAYOUT


def lift_bias(env, v):
    """Per-observation policy obs (78,) -> residual action; ``v`` may be a traced scalar.  vmap for batches."""
    r = env.cfg.residual
    up = jnp.array([0.0, 0.0, 1.0]) * v
    if r.space == "tcp":
        return lambda obs: jnp.clip(up / jnp.asarray(r.tcp_scale), -1.0, 1.0)
    scale = jnp.asarray(r.scale)
    lo = LAYOUT["crane_q"][0]

    def act(obs):
        q = obs[lo : lo + 7]  # newest crane joint positions
        return jnp.clip(jnp.linalg.pinv(tcp_jacobian(env.model, q)) @ up / scale, -1.0, 1.0)

    return act
