"""The 78-d policy observation of the paper's Table 1, in this fixed order (newest sample first):

  [ 0:21]  crane joint positions q_1..7 at t, t-1, t-2
  [21:42]  crane joint velocities
  [42:48]  discharge-unit (passive cardan) joint positions at t, t-1, t-2
  [48:54]  discharge-unit joint velocities
  [54:63]  active reference point relative to the TCP, p^ref_m - p^tcp, at t, t-1, t-2
  [63]     tube delta delta_tube
  [64:71]  previous nominal action u_nor (joint velocities)
  [71:78]  previous residual action a_{t-1}: the policy's output, clipped to [-1, 1], in every segment
           (with residual.space "tcp" the 3 TCP components, then 4 zeros)

Reference points are given relative to the TCP (not in world coordinates) so the policy sees the same
numbers for the same geometric situation anywhere in the workspace.

Why the policy's own previous action and not the velocity actually added (which is zero outside
segment B): PPO's running observation normaliser sees only segment A in its first batches, so a
feature that is exactly zero there gets the normaliser's floor std of 1e-6, and when segment B starts
its normalised value is ~1e4 (measured: up to 2.9e4 with a 0.3-std exploring policy). That blew up the
first PPO updates (Brax's kl_mean of 1.4e3 after 512k steps of the cpu preset). The action the policy
emitted varies from the first step on.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

HISTORY = 3
OBS_SIZE = 78
LAYOUT = {
    "crane_q": (0, 21),
    "crane_qd": (21, 42),
    "unit_q": (42, 48),
    "unit_qd": (48, 54),
    "ref_rel": (54, 63),
    "tube_delta": (63, 64),
    "prev_u_nor": (64, 71),
    "prev_action": (71, 78),
}


@struct.dataclass
class ObsHistory:
    crane_q: jax.Array  # (3, 7)
    crane_qd: jax.Array  # (3, 7)
    unit_q: jax.Array  # (3, 2)
    unit_qd: jax.Array  # (3, 2)
    ref_rel: jax.Array  # (3, 3)


def init_history(crane_q, crane_qd, unit_q, unit_qd, ref_rel) -> ObsHistory:
    rep = lambda x: jnp.repeat(x[None], HISTORY, axis=0)  # noqa: E731
    return ObsHistory(rep(crane_q), rep(crane_qd), rep(unit_q), rep(unit_qd), rep(ref_rel))


def push(hist: ObsHistory, crane_q, crane_qd, unit_q, unit_qd, ref_rel) -> ObsHistory:
    roll = lambda h, x: jnp.concatenate([x[None], h[:-1]], axis=0)  # noqa: E731
    return ObsHistory(
        roll(hist.crane_q, crane_q),
        roll(hist.crane_qd, crane_qd),
        roll(hist.unit_q, unit_q),
        roll(hist.unit_qd, unit_qd),
        roll(hist.ref_rel, ref_rel),
    )


def build(hist: ObsHistory, tube_delta, prev_u_nor, prev_action):
    obs = jnp.concatenate(
        [
            hist.crane_q.ravel(),
            hist.crane_qd.ravel(),
            hist.unit_q.ravel(),
            hist.unit_qd.ravel(),
            hist.ref_rel.ravel(),
            jnp.atleast_1d(tube_delta),
            prev_u_nor,
            prev_action,
        ]
    )
    return obs
