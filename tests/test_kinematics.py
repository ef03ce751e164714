"""The jnp chain kinematics must agree with MuJoCo's own; the reset IK must converge."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from crane_mjx.sim.config import EnvConfig
from crane_mjx.sim.ik import reachable_targets, solve_position_ik
from crane_mjx.sim.model import (
    CraneModel,
    chain_fk,
    hanging_swing_qpos,
    swing_state,
    tcp_jacobian,
)


@pytest.fixture(scope="module")
def model():
    return CraneModel(EnvConfig())


def test_chain_fk_matches_mujoco(model):
    rng = np.random.default_rng(1)
    d = mujoco.MjData(model.mj_model)
    fk = jax.jit(lambda q: chain_fk(model, q))
    for _ in range(20):
        d.qpos[:] = 0
        d.qpos[:11] = rng.uniform(-1.5, 1.5, 11)
        d.qpos[3:7] = rng.uniform(0, 1.55, 4)
        d.qpos[model.container_qpos + 3] = 1.0
        mujoco.mj_kinematics(model.mj_model, d)
        out = fk(jnp.asarray(d.qpos, jnp.float32))
        np.testing.assert_allclose(out["tcp"], d.site("tcp").xpos, atol=2e-5)
        np.testing.assert_allclose(out["hook"], d.site("hook_point").xpos, atol=2e-5)
        np.testing.assert_allclose(out["unit_rot"], d.body("du_rotator").xmat.reshape(3, 3), atol=2e-5)


def test_jacobian_matches_mujoco(model):
    rng = np.random.default_rng(2)
    d = mujoco.MjData(model.mj_model)
    d.qpos[model.container_qpos + 3] = 1.0
    d.qpos[:7] = [0.4, 0.6, -0.9, 0.5, 0.2, 1.0, 0.3]
    mujoco.mj_forward(model.mj_model, d)
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model.mj_model, d, jacp, None, model.mj_model.site("tcp").id)
    ours = tcp_jacobian(model, jnp.asarray(d.qpos[:7], jnp.float32))
    np.testing.assert_allclose(ours, jacp[:, model.crane_dof], atol=1e-4)
    del rng


def test_swing_state_of_hanging_unit_is_zero(model):
    q = jnp.array([0.3, 0.7, -1.1, 0.4, 0.4, 0.4, 0.4])
    qpos = jnp.zeros(model.nq).at[model.crane_qpos].set(q).at[model.swing_qpos].set(hanging_swing_qpos(q))
    theta, theta_dot, angle, tcp, _, hook = swing_state(model, qpos, jnp.zeros(model.nv))
    np.testing.assert_allclose(theta, 0.0, atol=1e-6)
    assert float(angle) < 1e-3
    np.testing.assert_allclose(tcp - hook, [0, 0, model.hook_depth], atol=1e-5)


def test_swing_sign_and_rate(model):
    """Tilting the unit towards +x in the world gives theta_x > 0; the rate is d(theta)/dt."""
    q = jnp.array([0.0, 0.5, -0.5, 0.3, 0.3, 0.3, 0.3])  # boom along +x, tip frame level
    base = jnp.zeros(model.nq).at[model.crane_qpos].set(q).at[model.swing_qpos].set(hanging_swing_qpos(q))
    eps = 0.05
    # swing_pitch about the tip's +y axis: a positive rotation moves -z towards -x, so use -eps for +x
    qpos = base.at[model.swing_qpos[0]].add(-eps)
    qvel = jnp.zeros(model.nv).at[model.swing_dof[0]].set(-0.2)
    theta, theta_dot, angle, *_ = swing_state(model, qpos, qvel)
    assert float(theta[0]) == pytest.approx(eps, abs=1e-4)
    assert float(theta_dot[0]) == pytest.approx(0.2, abs=1e-3)
    assert float(angle) == pytest.approx(eps, abs=1e-4)


def test_ik_converges_on_random_reachable_targets(model):
    """Targets from forward kinematics of random in-range configurations (500 of them)."""
    cfg = EnvConfig()
    targets, _ = reachable_targets(model, jax.random.PRNGKey(0), 500, cfg.ik)
    # keep the task-relevant half-space above the truck bed and outside the column
    radial = jnp.linalg.norm(targets[:, :2], axis=1)
    keep = (targets[:, 2] > 1.5) & (radial > 3.0) & (radial < 11.0)
    targets = targets[keep]
    assert targets.shape[0] > 100
    q, err = jax.jit(jax.vmap(lambda t: solve_position_ik(model, t, cfg.ik)))(targets)
    err = np.asarray(err)
    assert np.median(err) < 1e-3
    assert np.mean(err < 5e-3) > 0.97, f"IK failed on {np.mean(err >= 5e-3):.1%} of reachable targets"
    lo, hi = model.joint_range[:, 0], model.joint_range[:, 1]
    assert np.all((np.asarray(q) >= lo - 1e-6) & (np.asarray(q) <= hi + 1e-6))


@pytest.mark.slow(seconds=5)
def test_episode_start_targets_are_solved_exactly(env, batched):
    """Every reset's IK puts the TCP inside the start cube above the B start (IK converged): 64 episode starts,
    8 at a time through the suite's shared compiled reset."""
    from conftest import BATCH

    reset, _ = batched
    keys = jax.random.split(jax.random.PRNGKey(3), 64).reshape(-1, BATCH, 2)
    sides = jnp.where(jnp.arange(64) < 32, 1.0, -1.0).reshape(-1, BATCH)
    parts = [reset(k, s) for k, s in zip(keys, sides)]
    states = jax.tree.map(lambda *x: jnp.concatenate(x), *parts)
    tcp = np.asarray(states.task.kin.tcp)
    # start cube: within edge/2 horizontally of the B start and around tcp_cube_height above it
    b0 = np.asarray(states.task.points[:, env.cfg.task.points_per_segment[0]])  # last A point = B start
    off = tcp - b0
    edge = env.cfg.task.tcp_cube_edge
    assert np.all(np.abs(off[:, :2]) <= edge / 2 + 5e-3)
    assert np.all(np.abs(off[:, 2] - env.cfg.task.tcp_cube_height) <= edge / 2 + 5e-3)
