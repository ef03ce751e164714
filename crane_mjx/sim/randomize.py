"""Domain randomisation, sampled per episode at every reset and applied inside the jitted step.

The sampled ``EpisodeParams`` live in the env state, so resampling is just part of ``reset(key)``;
``apply_to_model`` writes the container mass/COM/inertia and the passive-joint damping/friction into
the mjx.Model leaves.  Under ``vmap`` those leaves become batched: each env simulates its own model.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from crane_mjx.sim.config import RandomizationConfig
from crane_mjx.sim.model import CraneModel


@struct.dataclass
class EpisodeParams:
    container_mass: jax.Array  # () kg
    container_com: jax.Array  # (3,) m, in the container frame (origin: bottom-face centre)
    kp_scale: jax.Array  # (7,) actuator stiffness scale per crane joint
    kd_scale: jax.Array  # (7,) actuator damping scale per crane joint
    passive_damping_scale: jax.Array  # (2,) cardan joint damping scale
    passive_friction_scale: jax.Array  # (2,) cardan joint friction-loss scale
    gain_scale: jax.Array  # () scale of the nominal admittance tracking gains


def nominal_params(model: CraneModel) -> EpisodeParams:
    return EpisodeParams(
        container_mass=jnp.asarray(model.container_nominal_mass, jnp.float32),
        container_com=jnp.asarray(model.container_nominal_ipos, jnp.float32),
        kp_scale=jnp.ones(7), kd_scale=jnp.ones(7),
        passive_damping_scale=jnp.ones(2), passive_friction_scale=jnp.ones(2),
        gain_scale=jnp.ones(()),
    )


def sample_params(key, model: CraneModel, cfg: RandomizationConfig, scale_range=None) -> EpisodeParams:
    """One episode's parameters; ``scale_range`` (may be a traced (2,) array) overrides cfg.scale_range."""
    if not cfg.enabled:
        return nominal_params(model)
    k = jax.random.split(key, 8)
    lo, hi = cfg.scale_range if scale_range is None else (scale_range[0], scale_range[1])
    scale = lambda kk, shape=(): jax.random.uniform(kk, shape, minval=lo, maxval=hi)  # noqa: E731
    mass = jax.random.uniform(k[0], minval=cfg.container_mass[0], maxval=cfg.container_mass[1])
    com_xy = jax.random.uniform(k[1], (2,), minval=-cfg.com_offset_xy, maxval=cfg.com_offset_xy)
    com_z = jax.random.uniform(k[2], minval=cfg.com_height[0], maxval=cfg.com_height[1])
    return EpisodeParams(
        container_mass=mass,
        container_com=jnp.concatenate([com_xy, com_z[None]]),
        kp_scale=scale(k[3], (7,)), kd_scale=scale(k[4], (7,)),
        passive_damping_scale=scale(k[5], (2,)), passive_friction_scale=scale(k[6], (2,)),
        gain_scale=scale(k[7]),
    )


def apply_to_model(mjx_model, model: CraneModel, params: EpisodeParams):
    """The episode's mjx.Model: container mass/COM (inertia scaled with mass), passive joint damping."""
    b = model.container_body
    ratio = params.container_mass / model.container_nominal_mass
    inertia = jnp.asarray(model.container_nominal_inertia) * ratio
    dofs = model.swing_dof
    return mjx_model.replace(
        body_mass=mjx_model.body_mass.at[b].set(params.container_mass),
        body_ipos=mjx_model.body_ipos.at[b].set(params.container_com),
        body_inertia=mjx_model.body_inertia.at[b].set(inertia),
        dof_damping=mjx_model.dof_damping.at[dofs].set(
            jnp.asarray(model.passive_damping) * params.passive_damping_scale),
        dof_frictionloss=mjx_model.dof_frictionloss.at[dofs].set(
            jnp.asarray(model.passive_frictionloss) * params.passive_friction_scale),
    )
