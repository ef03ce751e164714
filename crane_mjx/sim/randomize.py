"""Domain randomisation, sampled per episode at every reset and applied inside the jitted step.

The sampled ``EpisodeParams`` live in the env state, so resampling is just part of ``reset(key)``;
``model_values`` turns them into the container mass/COM/inertia and the passive-joint damping/friction of
the episode's model, which ``apply_to_model`` writes into the mjx.Model leaves (under ``vmap`` those leaves
become batched: each env simulates its own model) and the native back-end into each env's MjModel copy.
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
        kp_scale=jnp.ones(7),
        kd_scale=jnp.ones(7),
        passive_damping_scale=jnp.ones(2),
        passive_friction_scale=jnp.ones(2),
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
        kp_scale=scale(k[3], (7,)),
        kd_scale=scale(k[4], (7,)),
        passive_damping_scale=scale(k[5], (2,)),
        passive_friction_scale=scale(k[6], (2,)),
        gain_scale=scale(k[7]),
    )


# the model fields an episode's parameters set: (field of MjModel / mjx.Model, CraneModel attribute naming the
# row(s), values per env); the MJX back-end writes them into the mjx.Model leaves, the native one into each
# env's MjModel copy (crane_mjx.sim.physics), both from the same ``model_values``
MODEL_FIELDS = (
    ("body_mass", "container_body", 1),
    ("body_ipos", "container_body", 3),
    ("body_inertia", "container_body", 3),
    ("dof_damping", "swing_dof", 2),
    ("dof_frictionloss", "swing_dof", 2),
)


@struct.dataclass
class ModelValues:
    """The values an episode's parameters give the model fields of ``MODEL_FIELDS``, in their order."""

    body_mass: jax.Array  # () container mass
    body_ipos: jax.Array  # (3,) container COM
    body_inertia: jax.Array  # (3,) container principal inertia, scaled with the mass
    dof_damping: jax.Array  # (2,) cardan joints
    dof_frictionloss: jax.Array  # (2,) cardan joints

    def flat(self) -> jax.Array:
        """One (11,) vector, fields in ``MODEL_FIELDS`` order (the native back-end's episode model)."""
        return jnp.concatenate([jnp.reshape(getattr(self, name), (-1,)) for name, _, _ in MODEL_FIELDS])


def model_values(model: CraneModel, params: EpisodeParams) -> ModelValues:
    """Container mass/COM (inertia scaled with the mass), passive joint damping and friction of the episode."""
    ratio = params.container_mass / model.container_nominal_mass
    return ModelValues(
        body_mass=params.container_mass,
        body_ipos=params.container_com,
        body_inertia=jnp.asarray(model.container_nominal_inertia) * ratio,
        dof_damping=jnp.asarray(model.passive_damping) * params.passive_damping_scale,
        dof_frictionloss=jnp.asarray(model.passive_frictionloss) * params.passive_friction_scale,
    )


def model_value_fields(model: CraneModel) -> list[tuple[str, object, int, int]]:
    """(field, row index, start, end in ``ModelValues.flat()``) per entry of ``MODEL_FIELDS``."""
    out, start = [], 0
    for name, rows, size in MODEL_FIELDS:
        out.append((name, getattr(model, rows), start, start + size))
        start += size
    return out


def apply_to_model(mjx_model, model: CraneModel, params: EpisodeParams):
    """The episode's mjx.Model: ``model_values`` written into the fields of ``MODEL_FIELDS``."""
    values = model_values(model, params)
    changes = {}
    for name, rows, _ in MODEL_FIELDS:
        changes[name] = getattr(mjx_model, name).at[getattr(model, rows)].set(getattr(values, name))
    return mjx_model.replace(**changes)
