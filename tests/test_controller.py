"""The nominal controller as one pure function (controller.nominal_velocity), on hand-made inputs: no model,
no env. A Jacobian [I 0] makes the damped least-squares IK exact to write down: J J+ = I / (1 + lambda^2)."""

import jax.numpy as jnp
import numpy as np

from crane_mjx.sim import controller as ctl
from crane_mjx.sim.config import AdmittanceConfig, AntiSwingConfig, IKConfig

DT = 0.02
JAC = jnp.concatenate([jnp.eye(3), jnp.zeros((3, 4))], axis=1)
IK = IKConfig()
Q = jnp.asarray(IK.posture)  # at the comfortable posture: no posture pull
ANTISWING = AntiSwingConfig()


def step(state=None, *, tcp=(1.0, 0.0, 2.0), x_ref=None, theta=(0.0, 0.0), antiswing=ANTISWING, k_theta=4.0):
    tcp = jnp.asarray(tcp)
    controller = ctl.NominalController(
        admittance=AdmittanceConfig(), antiswing=antiswing, ik=IK, k_theta=k_theta, k_omega=1.5, dt=DT
    )
    kin = ctl.Kinematics(
        tcp=tcp,
        tcp_vel=jnp.zeros(3),
        hook=tcp,
        theta=jnp.asarray(theta),
        theta_dot=jnp.zeros(2),
        swing=jnp.float32(0.0),
    )
    target = ctl.ReferenceTarget(
        point=tcp if x_ref is None else jnp.asarray(x_ref), velocity=jnp.zeros(3), direction=jnp.array([0.0, 0.0, 1.0])
    )
    state = ctl.nominal_init(tcp) if state is None else state
    return ctl.nominal_velocity(controller, state, kin, Q, JAC, target, gain_scale=1.0)


def test_at_rest_on_the_reference_it_commands_nothing():
    u, state = step()
    np.testing.assert_array_equal(np.asarray(u), 0.0)
    np.testing.assert_array_equal(np.asarray(state.admittance.v_d), 0.0)


def test_a_reference_above_the_tcp_gives_an_upward_velocity_that_the_ik_realises():
    u, state = step(x_ref=(1.0, 0.0, 2.1))
    kp = AdmittanceConfig().kp
    # one Euler step from rest: v_d = dt * Kp * e_p / M_d (M_d = 1), straight up
    np.testing.assert_allclose(np.asarray(state.admittance.v_d), [0.0, 0.0, DT * kp * 0.1], rtol=1e-5)
    np.testing.assert_allclose(np.asarray(JAC @ u), np.asarray(state.admittance.v_d) / (1 + IK.damping**2), rtol=1e-5)
    # the error along the segment is look-ahead, not tracking error: the integral stays empty
    np.testing.assert_array_equal(np.asarray(state.admittance.e_i), 0.0)
    # the admittance state carries over: the next step accelerates further
    _, later = step(state, x_ref=(1.0, 0.0, 2.1))
    assert float(later.admittance.v_d[2]) > float(state.admittance.v_d[2])


def test_swing_filtered_and_damped_only_with_anti_swing_on():
    alpha = AntiSwingConfig().filter_alpha
    u, state = step(theta=(0.1, 0.0))
    np.testing.assert_allclose(np.asarray(state.theta_f), [alpha * 0.1, 0.0], rtol=1e-6)
    # a_xy = w_s k_theta theta_f, integrated by the admittance for one step
    np.testing.assert_allclose(np.asarray(state.admittance.v_d), [DT * 4.0 * alpha * 0.1, 0.0, 0.0], rtol=1e-5)
    off, state_off = step(theta=(0.1, 0.0), antiswing=AntiSwingConfig(enabled=False))
    np.testing.assert_array_equal(np.asarray(off), 0.0)
    np.testing.assert_allclose(np.asarray(state_off.theta_f), [alpha * 0.1, 0.0], rtol=1e-6)  # still filtered
