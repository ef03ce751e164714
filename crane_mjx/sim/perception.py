"""Perception of the container pose: what the nominal controller and the policy are told, not the truth.

The paper gives the controller the container's exact pose (its section 5 names perception error as a limit).
With ``perception.enabled`` the env instead measures the pose (x, y, z of the bottom-face centre, yaw) at every
control step as

    measured_t = true_t + bias + noise_t,   bias ~ N(0, diag(bias_std^2)) once per episode,
                                            noise_t ~ N(0, diag(noise_std^2)) every step,

and the controller uses the measurement of ``latency_steps`` control steps ago: the reference trajectory (its
segment B and C end points, and the approach curve from the start TCP to them) is rebuilt from that pose every
step, and the rotator turns the hook beam to its yaw. ``true_t`` is the container's pose in the physics state;
it changes only if the hooks push the container. Once the active control point is in segment C (the lift) the
pose is no longer updated: the container then hangs on the hooks, and re-planning the lift from a rising
container would chase it.

Everything the task measures -- success, the container's height, the reward's lifting term -- stays on the true
state. With ``perception.enabled`` false (the default) none of this is traced: the env is the paper's, and
the regression reference is unchanged.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from crane_mjx.sim.config import PerceptionConfig


@struct.dataclass
class PerceptionState:
    key: jax.Array  # PRNG key of the per-step noise
    bias: jax.Array  # (4,) this episode's bias: x, y, z (m), yaw (rad)
    buffer: jax.Array  # (latency_steps + 1, 4) measurements, newest first
    perceived: jax.Array  # (4,) what the controller uses this step: buffer[-1]


def std_vectors(cfg: PerceptionConfig) -> tuple[jax.Array, jax.Array]:
    """(bias std, per-step noise std) as (4,) vectors over x, y, z, yaw."""
    bias = jnp.array([cfg.position_bias_std, cfg.position_bias_std, cfg.height_bias_std, cfg.yaw_bias_std])
    noise = jnp.array([cfg.position_noise_std, cfg.position_noise_std, cfg.height_noise_std, cfg.yaw_noise_std])
    return bias, noise


def pose_vector(pos, yaw) -> jax.Array:
    return jnp.concatenate([jnp.asarray(pos, jnp.float32), jnp.atleast_1d(jnp.asarray(yaw, jnp.float32))])


def init(key, cfg: PerceptionConfig, true_pose: jax.Array) -> PerceptionState:
    """An episode's perception: its bias, and a buffer filled with the first measurement (no older ones exist)."""
    k_bias, k_noise, k_next = jax.random.split(key, 3)
    bias_std, noise_std = std_vectors(cfg)
    bias = bias_std * jax.random.normal(k_bias, (4,))
    first = true_pose + bias + noise_std * jax.random.normal(k_noise, (4,))
    buffer = jnp.repeat(first[None], cfg.latency_steps + 1, axis=0)
    return PerceptionState(key=k_next, bias=bias, buffer=buffer, perceived=buffer[-1])


def disabled(cfg: PerceptionConfig, true_pose: jax.Array) -> PerceptionState:
    """The state carried when perception is off: the true pose, never updated (keeps the State's structure)."""
    buffer = jnp.repeat(true_pose[None], cfg.latency_steps + 1, axis=0)
    return PerceptionState(key=jax.random.PRNGKey(0), bias=jnp.zeros(4), buffer=buffer, perceived=true_pose)


def observe(state: PerceptionState, cfg: PerceptionConfig, true_pose: jax.Array, update) -> PerceptionState:
    """One control step: a new measurement enters the buffer (if ``update``), the oldest one is perceived."""
    k_noise, k_next = jax.random.split(state.key)
    _, noise_std = std_vectors(cfg)
    measured = true_pose + state.bias + noise_std * jax.random.normal(k_noise, (4,))
    buffer = jnp.concatenate([measured[None], state.buffer[:-1]], axis=0)
    buffer = jnp.where(update, buffer, state.buffer)
    return PerceptionState(key=k_next, bias=state.bias, buffer=buffer, perceived=buffer[-1])
