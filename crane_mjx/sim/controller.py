"""Nominal controller of the paper (section 3.2.1) as pure jnp functions, plus the joint-level PID.

Pipeline per control step:
  admittance_step      F_cmd = s_g (Kp e_p + Kv e_v + Ki e_i) + M_d a_xy ;
                       M_d v_d' + D_d v_d + K_d (x_d - x_ref) = F_cmd
  antiswing_accel      a_xy = w_s [k_th th_x + k_w th_x', k_th th_y + k_w th_y', 0]  on low-pass filtered swing
  dls_ik               u_nor = J+ v_d + (I - J+ J) k_ns W (q_c - q)
  joint_pid_torque     tau = Kp (q_ref - q) + Kd (u - qdot) + Ki int(q_ref - q), torque-limited, q_ref' = u
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from flax import struct

from crane_mjx.sim.config import AdmittanceConfig, AntiSwingConfig, IKConfig
from crane_mjx.sim.model import GRAVITY


# ------------------------------------------------------------------ anti-swing
def antiswing_gains(length, omega_n, zeta):
    """k_theta(L) = L wn^2 - g,  k_omega(L) = 2 zeta L wn  (paper, eq. 9).

    With a_TCP = k_theta theta + k_omega theta_dot the linearised pendulum L th'' + g th = -a_TCP
    becomes th'' + (k_omega / L) th' + ((g + k_theta) / L) th = 0, i.e. natural frequency wn and
    damping ratio zeta.
    """
    k_theta = length * omega_n**2 - GRAVITY
    k_omega = 2.0 * zeta * length * omega_n
    return k_theta, k_omega


def low_pass(previous, measurement, alpha):
    """x^{k+1} = (1 - alpha) x^k + alpha measurement."""
    return (1.0 - alpha) * previous + alpha * measurement


def antiswing_accel(theta_f, theta_dot_f, k_theta, k_omega, weight):
    """Horizontal TCP acceleration that damps the swing, zero vertical component."""
    a = weight * (k_theta * theta_f + k_omega * theta_dot_f)
    return jnp.concatenate([a, jnp.zeros(1)])


# ------------------------------------------------------------------ admittance
@struct.dataclass
class AdmittanceState:
    v_d: jax.Array  # (3,) desired TCP velocity
    x_d: jax.Array  # (3,) integrated desired position (only used with K_d > 0)
    e_i: jax.Array  # (3,) integral of the position error


def admittance_init(x):
    return AdmittanceState(v_d=jnp.zeros(3), x_d=x, e_i=jnp.zeros(3))


def admittance_step(
    state: AdmittanceState, x, v, x_ref, v_ref, a_xy, cfg: AdmittanceConfig, dt, gain_scale=1.0, path_dir=None
):
    """One explicit-Euler step of the admittance model; returns the new state (v_d saturated).

    ``gain_scale`` is the domain-randomised scale of the tracking gains.  If ``path_dir`` (unit
    tangent of the active segment) is given, the integral only accumulates the cross-track part of
    e_p: the along-track part is the look-ahead of the moving control point, not a tracking error,
    and integrating it winds the integrator up on every long segment.
    """
    kp, kv, ki, mass, damping, stiffness = cfg.kp, cfg.kv, cfg.ki, cfg.mass, cfg.damping, cfg.stiffness
    i_lim = cfg.integral_limit
    e_p = x_ref - x
    e_v = v_ref - v
    e_int = e_p if path_dir is None else e_p - jnp.dot(e_p, path_dir) * path_dir
    e_i = jnp.clip(state.e_i + dt * e_int, -i_lim, i_lim)
    f_cmd = gain_scale * (kp * e_p + kv * e_v + ki * e_i) + mass * a_xy
    v_dot = (f_cmd - damping * state.v_d - stiffness * (state.x_d - x_ref)) / mass
    v_d = saturate_norm(state.v_d + dt * v_dot, cfg.v_max)
    return AdmittanceState(v_d=v_d, x_d=state.x_d + dt * v_d, e_i=e_i)


def saturate_norm(v, v_max):
    """sat_{v_max}(v): scale v down to norm v_max, keeping its direction."""
    n = jnp.linalg.norm(v)
    return v * jnp.minimum(1.0, v_max / (n + 1e-12))


# ------------------------------------------------------------------ IK
def dls_pinv(jac, damping):
    """J+_lambda = J^T (J J^T + lambda^2 I)^-1."""
    jjt = jac @ jac.T + damping**2 * jnp.eye(jac.shape[0])
    return jac.T @ jnp.linalg.solve(jjt, jnp.eye(jac.shape[0]))


def dls_ik(jac, v_d, q, q_c, damping, k_ns, posture_weight):
    """u_nor = J+ v_d + (I - J+ J) k_ns W (q_c - q)  (paper, eq. 10)."""
    j_pinv = dls_pinv(jac, damping)
    null = jnp.eye(jac.shape[1]) - j_pinv @ jac
    return j_pinv @ v_d + null @ (k_ns * posture_weight * (q_c - q))


# ------------------------------------------------------------------ the nominal controller, composed
@struct.dataclass
class NominalState:
    """What the nominal controller carries from one control step to the next."""

    admittance: AdmittanceState
    theta_f: jax.Array  # (2,) low-pass filtered swing angles
    theta_dot_f: jax.Array  # (2,) and their rates


def nominal_init(tcp) -> NominalState:
    return NominalState(admittance=admittance_init(tcp), theta_f=jnp.zeros(2), theta_dot_f=jnp.zeros(2))


@struct.dataclass
class Kinematics:
    """What the controllers read of the crane at the end of a control step (``model.swing_state``)."""

    tcp: jax.Array  # (3,) TCP position, world frame, m
    tcp_vel: jax.Array  # (3,) m/s
    hook: jax.Array  # (3,) hook crook centre, m
    theta: jax.Array  # (2,) swing tilt in world x and y, rad
    theta_dot: jax.Array  # (2,) rad/s
    swing: jax.Array  # () angle to gravity, rad


@struct.dataclass
class ReferenceTarget:
    """The active point of the reference path and how it moves (``trajectory``)."""

    point: jax.Array  # (3,) x_ref, m
    velocity: jax.Array  # (3,) v_ref, m/s
    direction: jax.Array  # (3,) unit tangent of the active segment


@dataclasses.dataclass(frozen=True)
class NominalController:
    """The nominal controller's constants for one env: its three configs, the anti-swing gains
    (``antiswing_gains`` of the pendulum length) and the control period."""

    admittance: AdmittanceConfig
    antiswing: AntiSwingConfig
    ik: IKConfig
    k_theta: float
    k_omega: float
    dt: float  # s


def nominal_velocity(
    controller: NominalController, state: NominalState, kin: Kinematics, q, jac, target: ReferenceTarget, gain_scale
):
    """The paper's nominal controller for one control step (section 3.2.1): anti-swing acceleration on the
    filtered swing, the admittance's desired TCP velocity towards the reference, and the joint velocities
    u_nor that realise it (DLS IK with a posture pull). Returns (u_nor (7,), the new state).

    q: crane joints (7,); jac: TCP Jacobian at q (3, 7); gain_scale: the episode's scale of the tracking gains."""
    c = controller
    theta_f = low_pass(state.theta_f, kin.theta, c.antiswing.filter_alpha)
    theta_dot_f = low_pass(state.theta_dot_f, kin.theta_dot, c.antiswing.filter_alpha)
    weight = c.antiswing.weight if c.antiswing.enabled else 0.0
    a_xy = antiswing_accel(theta_f, theta_dot_f, c.k_theta, c.k_omega, weight)
    adm = admittance_step(
        state.admittance,
        kin.tcp,
        kin.tcp_vel,
        target.point,
        target.velocity,
        a_xy,
        c.admittance,
        c.dt,
        gain_scale,
        target.direction,
    )
    q_c = jnp.asarray(c.ik.posture).at[0].set(q[0])  # no posture pull on the slew
    u_nor = dls_ik(jac, adm.v_d, q, q_c, c.ik.damping, c.ik.nullspace_gain, jnp.asarray(c.ik.posture_weight))
    return u_nor, NominalState(admittance=adm, theta_f=theta_f, theta_dot_f=theta_dot_f)


# ------------------------------------------------------------------ joint PID
@struct.dataclass
class JointPIDState:
    q_ref: jax.Array  # (7,) integrated position reference
    integral: jax.Array  # (7,) integral of (q_ref - q), in torque units / Ki


def joint_pid_torque(state: JointPIDState, q, qd, u, kp, kd, ki, torque_limit):
    """Torque of the joint PID on the velocity command u (position reference integrated from u)."""
    tau = kp * (state.q_ref - q) + kd * (u - qd) + ki * state.integral
    return jnp.clip(tau, -torque_limit, torque_limit)


def joint_pid_advance(state: JointPIDState, q, u, dt, joint_range, ki, torque_limit, integral_limit):
    """Integrate q_ref with u (kept within the joint range) and the error integral (anti-windup)."""
    q_ref = jnp.clip(state.q_ref + dt * u, joint_range[:, 0], joint_range[:, 1])
    integral = state.integral + dt * (q_ref - q)
    bound = integral_limit * torque_limit / jnp.maximum(ki, 1e-9)
    return JointPIDState(q_ref=q_ref, integral=jnp.clip(integral, -bound, bound))


def pd_torque(q, qd, q_target, kp, kd, limit):
    return jnp.clip(kp * (q_target - q) - kd * qd, -limit, limit)


def rate_limit(current, target, max_step):
    return current + jnp.clip(target - current, -max_step, max_step)


def wrap_angle(a):
    return jnp.arctan2(jnp.sin(a), jnp.cos(a))
