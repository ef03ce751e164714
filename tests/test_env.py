"""Integration: the jitted, batched env runs without NaN, and a large batch does not hang on CPU."""

import os
import pathlib
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from crane_mjx.sim.env import METRIC_KEYS
from crane_mjx.sim.model import tcp_jacobian
from crane_mjx.sim.observations import LAYOUT, OBS_SIZE

ROOT = pathlib.Path(__file__).resolve().parent.parent


@pytest.mark.slow(seconds=130)
def test_short_batched_rollout_has_no_nan(env, batched):
    reset, step = batched
    n = 8
    state = reset(jax.random.split(jax.random.PRNGKey(0), n), jnp.where(jnp.arange(n) < 4, 1.0, -1.0))
    assert state.obs.shape == (n, OBS_SIZE) == (n, 78)
    for _ in range(100):
        state = step(state, jnp.zeros((n, 7)))
    for leaf in jax.tree.leaves(state):
        if jnp.issubdtype(jnp.asarray(leaf).dtype, jnp.floating):
            assert np.all(np.isfinite(np.asarray(leaf)))
    assert set(METRIC_KEYS) <= set(state.metrics)
    assert not np.any(np.asarray(state.done)), "nominal controller terminated within 2 s"
    # TCP moved along the reference and the reference advanced
    assert np.all(np.asarray(state.task.reached) > 5)
    lo, hi = LAYOUT["tube_delta"]
    np.testing.assert_allclose(state.obs[:, lo], state.metrics["tube_delta"], atol=1e-6)
    # the previous-action slot holds the policy's clipped action in every segment (here segment A), so
    # PPO's observation normaliser never sees a feature that is identically zero until segment B
    lo, hi = LAYOUT["prev_action"]
    np.testing.assert_array_equal(np.asarray(state.obs[:, lo:hi]), 0.0)
    state = step(state, jnp.full((n, 7), 2.0).at[:, 0].set(-0.5))
    assert np.all(np.asarray(state.metrics["segment"]) == 0)  # still in A: nothing applied the residual
    np.testing.assert_allclose(np.asarray(state.obs[:, lo]), -0.5)
    np.testing.assert_allclose(np.asarray(state.obs[:, lo + 1 : hi]), 1.0)


@pytest.mark.slow(seconds=5)
def test_residual_only_acts_in_segment_b():
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import tracking_antiswing_rrl
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv(replace(tracking_antiswing_rrl(), backend="native"))  # the residual's maths, not MJX's
    state = jax.jit(env.reset_side)(jax.random.PRNGKey(1), 1.0)
    u_nor = jnp.ones(7) * 0.01
    task = state.task
    action = jnp.ones(7)
    jac = tcp_jacobian(env.model, state.data.qpos[env.model.crane_qpos])
    for seg, expect in ((0, False), (1, True), (2, False)):
        u, u_res, _ = env._apply_residual(u_nor, action, jnp.int32(seg), task.kin, task.points[1], jac)
        assert bool(jnp.any(u_res != 0)) == expect
        if expect:
            np.testing.assert_allclose(u - u_nor, np.asarray(env.cfg.residual.scale), rtol=1e-6)
    # the hand-written lifting residual (crane_mjx.sim.scripted) moves the TCP straight up at v
    from crane_mjx.sim.scripted import lift_bias

    a = lift_bias(env, 0.03)(state.obs)
    assert np.all(np.abs(np.asarray(a)) < 1.0)  # not clipped here
    np.testing.assert_allclose(np.asarray(jac @ (jnp.asarray(env.cfg.residual.scale) * a)), [0, 0, 0.03], atol=1e-4)


@pytest.mark.slow(seconds=10)
def test_tcp_space_residual_moves_the_tcp_by_the_commanded_velocity():
    """residual.space = 'tcp': a 3-d action is a TCP velocity; J u_res reproduces it (up to the IK's
    damping), it acts only in B like the joint-space residual, and the observation pads it to 7."""
    from crane_mjx.fields import replace
    from crane_mjx.sim.config import tracking_antiswing_rrl
    from crane_mjx.sim.env import CraneLiftEnv

    env = CraneLiftEnv(replace(tracking_antiswing_rrl(), backend="native", **{"residual.space": "tcp"}))
    assert env.action_size == 3
    state = jax.jit(env.reset_side)(jax.random.PRNGKey(1), 1.0)
    jac = tcp_jacobian(env.model, state.data.qpos[env.model.crane_qpos])
    u_nor = jnp.zeros(7)
    for action in (jnp.array([0.0, 0.0, 1.0]), jnp.array([0.4, -0.6, 0.2])):
        _, u_res, a7 = env._apply_residual(u_nor, action, jnp.int32(1), state.task.kin, state.task.points[1], jac)
        v_cmd = np.asarray(env.cfg.residual.tcp_scale) * np.asarray(action)
        np.testing.assert_allclose(np.asarray(jac @ u_res), v_cmd, atol=0.03 * np.abs(v_cmd).max())
        np.testing.assert_array_equal(np.asarray(a7), np.concatenate([np.asarray(action), np.zeros(4)]))
        _, u_res_a, _ = env._apply_residual(u_nor, action, jnp.int32(0), state.task.kin, state.task.points[1], jac)
        assert not bool(jnp.any(u_res_a != 0))
    # one env step takes a (3,) action and writes it, clipped and padded, into the observation
    state = jax.jit(env.step)(state, jnp.array([2.0, -0.5, 0.0]))
    lo, hi = LAYOUT["prev_action"]
    np.testing.assert_allclose(np.asarray(state.obs[lo:hi]), [1.0, -0.5, 0, 0, 0, 0, 0])


@pytest.mark.slow(seconds=65)
def test_large_batch_multistep_rollout_does_not_hang():
    """Batch 256 x 20 control steps (80 physics steps) in a subprocess under `timeout`.

    jaxlib 0.10.x deadlocks here (batched CPU Cholesky); a hang must fail the test, not stall CI.
    """
    code = (
        "import crane_mjx, jax, jax.numpy as jnp, numpy as np\n"
        f"from crane_mjx import _xla; _xla.enable_compilation_cache({str(ROOT / '.jax_cache')!r})\n"
        "from crane_mjx.sim.env import CraneLiftEnv\n"
        "env = CraneLiftEnv(); n = 256\n"
        "s = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), n))\n"
        "step = jax.jit(jax.vmap(env.step))\n"
        "def body(s, _): return step(s, jnp.zeros((n, 7))), None\n"
        "s, _ = jax.jit(lambda s: jax.lax.scan(body, s, None, length=20))(s)\n"
        "assert np.all(np.isfinite(np.asarray(s.data.qpos)))\n"
        "print('ok', int(s.task.step[0]))\n"
    )
    env_vars = dict(os.environ)
    proc = subprocess.run(
        ["timeout", "600", sys.executable, "-c", code], capture_output=True, text=True, env=env_vars, cwd=ROOT
    )
    assert proc.returncode == 0, f"rc={proc.returncode} (124 = hang)\n{proc.stderr[-3000:]}"
    assert "ok 20" in proc.stdout
