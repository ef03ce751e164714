"""Perception of the container pose (crane_mjx.sim.perception): the noise statistics are the config's, the
latency is the configured number of steps, the pose freezes once the lift starts, and the env with perception
on starts from the same physical state as without, re-plans its reference from the perceived pose and steps
without NaN. Perception off is the paper's env: tests/test_regression.py checks it against the reference."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import crane_mjx  # noqa: F401
from crane_mjx.sim import perception
from crane_mjx.sim.config import PerceptionConfig

CFG = PerceptionConfig(enabled=True)


def test_bias_and_noise_have_the_configured_spread():
    n, steps = 4000, 40
    pose = jnp.array([1.0, 6.0, 0.0, 1.5])
    states = jax.vmap(lambda k: perception.init(k, CFG, pose))(jax.random.split(jax.random.PRNGKey(0), n))
    bias_std, noise_std = (np.asarray(v) for v in perception.std_vectors(CFG))
    np.testing.assert_allclose(np.std(np.asarray(states.bias), axis=0), bias_std, rtol=0.05)
    np.testing.assert_allclose(np.mean(np.asarray(states.bias), axis=0), 0.0, atol=3 * bias_std.max() / np.sqrt(n))

    def run(state):
        def body(s, _):
            s = perception.observe(s, CFG, pose, jnp.bool_(True))
            return s, s.buffer[0]  # the newest measurement

        return jax.lax.scan(body, state, None, length=steps)[1]

    measured = np.asarray(jax.vmap(run)(states))  # (n, steps, 4)
    noise = measured - np.asarray(pose) - np.asarray(states.bias)[:, None, :]
    np.testing.assert_allclose(noise.reshape(-1, 4).std(axis=0), noise_std, rtol=0.03)
    # independent from step to step: lag-1 correlation near 0
    corr = np.corrcoef(noise[:, :-1, 0].ravel(), noise[:, 1:, 0].ravel())[0, 1]
    assert abs(corr) < 0.02


def test_latency_delays_by_the_configured_steps_and_the_lift_freezes_the_pose():
    quiet = dataclasses.replace(
        CFG,
        position_bias_std=0.0,
        height_bias_std=0.0,
        yaw_bias_std=0.0,
        position_noise_std=0.0,
        height_noise_std=0.0,
        yaw_noise_std=0.0,
        latency_steps=3,
    )
    state = perception.init(jax.random.PRNGKey(1), quiet, jnp.zeros(4))
    seen = []
    for t in range(1, 9):
        state = perception.observe(state, quiet, jnp.array([float(t), 0, 0, 0]), jnp.bool_(t <= 6))
        seen.append(float(state.perceived[0]))
    # the pose of step t reaches the controller at t + 3; before, the first measurement (0) repeats;
    # from step 7 on (the lift) nothing new enters, the buffer keeps moving out what it holds
    assert seen == [0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 3.0, 3.0]


def test_zero_latency_uses_the_newest_measurement():
    quiet = dataclasses.replace(CFG, latency_steps=0, position_noise_std=0.0, height_noise_std=0.0, yaw_noise_std=0.0)
    state = perception.init(jax.random.PRNGKey(2), quiet, jnp.zeros(4))
    state = perception.observe(state, quiet, jnp.array([0.5, 0, 0, 0]), jnp.bool_(True))
    np.testing.assert_allclose(state.perceived, jnp.array([0.5, 0, 0, 0]) + state.bias, atol=1e-7)


@pytest.mark.slow(seconds=20)
def test_env_with_perception_starts_alike_and_replans_from_the_perceived_pose():
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import PRESETS, validate
    from crane_mjx.sim.env import CraneLiftEnv

    base = validate(replace(PRESETS["tracking_antiswing"](), backend="native", **{"termination.episode_steps": 30}))
    on = CraneLiftEnv(replace(base, **{"perception.enabled": True}))
    off = CraneLiftEnv(base)
    keys = jax.random.split(jax.random.PRNGKey(3), 4)
    s_on = jax.jit(jax.vmap(on.reset))(keys)
    s_off = jax.jit(jax.vmap(off.reset))(keys)
    # the same physical start (container, crane, randomised parameters): only the controller's knowledge differs
    np.testing.assert_array_equal(np.asarray(s_on.data.qpos), np.asarray(s_off.data.qpos))
    np.testing.assert_array_equal(
        np.asarray(s_on.task.params.container_mass), np.asarray(s_off.task.params.container_mass)
    )
    # the reference's insertion end point moved by the perceived pose's error (a few cm), not more
    shift = np.linalg.norm(np.asarray(s_on.task.points - s_off.task.points)[:, -1], axis=-1)
    assert np.all(shift > 1e-4) and np.all(shift < 0.3)
    np.testing.assert_allclose(
        np.asarray(s_on.task.container_yaw), np.asarray(s_on.task.perception.perceived[:, 3]), atol=1e-6
    )

    v_step = jax.jit(jax.vmap(on.step))
    zeros = jnp.zeros((4, on.action_size))
    ends = []
    state = s_on
    for _ in range(12):
        state = v_step(state, zeros)
        ends.append(np.asarray(state.task.points[:, -1]))
        assert np.all(np.isfinite(np.asarray(state.obs)))
    # re-planned every step: the lift's end point jitters by the per-step noise (after the latency's first steps)
    jitter = np.std(np.diff(np.stack(ends[6:]), axis=0)[..., 0])
    assert 0.2 * CFG.position_noise_std < jitter < 5 * CFG.position_noise_std
    # the true container did not move: its pose in the physics state is the reset one
    np.testing.assert_allclose(
        np.asarray(jax.vmap(on.container_pose)(state.data))[:, :2],
        np.asarray(jax.vmap(on.container_pose)(s_on.data))[:, :2],
        atol=1e-3,
    )
