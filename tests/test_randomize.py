"""Domain randomisation: in range, different at every reset, and really applied to the physics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from crane_mjx.sim import randomize
from crane_mjx.sim.config import RandomizationConfig


def test_samples_stay_in_range(env):
    cfg = RandomizationConfig(scale_range=(0.1, 0.49))
    keys = jax.random.split(jax.random.PRNGKey(0), 2000)
    p = jax.vmap(lambda k: randomize.sample_params(k, env.model, cfg))(keys)
    for name in ("kp_scale", "kd_scale", "passive_damping_scale", "passive_friction_scale", "gain_scale"):
        v = np.asarray(getattr(p, name))
        assert v.min() >= 0.1 and v.max() <= 0.49, name
        assert v.max() - v.min() > 0.3, f"{name} does not cover its range"
    mass = np.asarray(p.container_mass)
    assert mass.min() >= 100 and mass.max() <= 700 and mass.max() - mass.min() > 500
    com = np.asarray(p.container_com)
    assert np.all(np.abs(com[:, :2]) <= cfg.com_offset_xy) and np.all((com[:, 2] >= 0.6) & (com[:, 2] <= 1.0))


def test_disabled_gives_nominal(env):
    p = randomize.sample_params(jax.random.PRNGKey(0), env.model, RandomizationConfig(enabled=False))
    assert float(p.gain_scale) == 1.0 and np.all(np.asarray(p.kp_scale) == 1.0)
    assert float(p.container_mass) == env.model.container_nominal_mass


@pytest.mark.slow(seconds=30)
def test_every_reset_resamples(env, batched):
    reset, _ = batched
    keys = jax.random.split(jax.random.PRNGKey(5), 8)
    sides = jnp.ones(8)
    a = reset(keys, sides)
    b = reset(jax.random.split(jax.random.PRNGKey(6), 8), sides)
    for name in ("container_mass", "gain_scale"):
        va, vb = np.asarray(getattr(a.task.params, name)), np.asarray(getattr(b.task.params, name))
        assert len(np.unique(va)) == 8, f"{name} repeats within a batch"
        assert np.all(va != vb), f"{name} identical across resets"
    ca, cb = np.asarray(a.data.qpos[:, 11:14]), np.asarray(b.data.qpos[:, 11:14])
    assert np.all(np.linalg.norm(ca - cb, axis=1) > 1e-3), "container pose not resampled"


def test_params_reach_the_mjx_model(env):
    p = randomize.sample_params(jax.random.PRNGKey(1), env.model, RandomizationConfig())
    m = randomize.apply_to_model(env.mjx_model, env.model, p)
    b = env.model.container_body
    assert float(m.body_mass[b]) == float(p.container_mass)
    np.testing.assert_allclose(m.body_ipos[b], p.container_com)
    np.testing.assert_allclose(
        m.dof_damping[env.model.swing_dof], env.model.passive_damping * np.asarray(p.passive_damping_scale), rtol=1e-6
    )
    np.testing.assert_allclose(
        m.dof_frictionloss[env.model.swing_dof],
        env.model.passive_frictionloss * np.asarray(p.passive_friction_scale),
        rtol=1e-6,
    )
