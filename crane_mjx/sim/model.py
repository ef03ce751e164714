"""The MJCF model and everything derived from it once, at load time (indices, chain geometry, gains).

``CraneModel`` is a plain Python object (static under jit).  The forward kinematics of the serial
chain column -> ... -> discharge-unit rotator is re-implemented here in pure jnp (``chain_fk``): it is
a handful of 3x3 products instead of a full ``mjx.kinematics`` over all bodies, so the controller
and the reset-time IK stay cheap.  A regression test checks it against MuJoCo's own kinematics.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from crane_mjx.sim._mjx import mjx
from crane_mjx.sim.config import EnvConfig

CRANE_JOINTS = ("slew", "main_boom", "outer_boom", "ext1", "ext2", "ext3", "ext4")
SWING_JOINTS = ("swing_pitch", "swing_roll")
CHAIN_BODIES = (
    "column",
    "main_boom",
    "outer_boom",
    "ext1",
    "ext2",
    "ext3",
    "ext4",
    "du_cardan",
    "du_hanger",
    "du_rotator",
)
GRAVITY = 9.81


@dataclasses.dataclass(frozen=True)
class ChainLink:
    pos: np.ndarray  # body position in the parent frame
    rot: np.ndarray  # body orientation in the parent frame (3x3)
    joint_type: int  # mjtJoint
    axis: np.ndarray  # joint axis in the body frame
    anchor: np.ndarray  # joint position in the body frame
    qpos_adr: int


class CraneModel:
    """Loads the MJCF and exposes the indices and constants the env needs."""

    def __init__(self, cfg: EnvConfig):
        mj = mujoco.MjModel.from_xml_path(cfg.model_path)
        mj.opt.timestep = cfg.physics_dt
        self.mj_model = mj
        self.mjx_model = mjx.put_model(mj)
        self.nq, self.nv, self.nu = mj.nq, mj.nv, mj.nu

        jid = lambda n: mj.joint(n).id  # noqa: E731
        self.crane_qpos = np.array([mj.jnt_qposadr[jid(n)] for n in CRANE_JOINTS])
        self.crane_dof = np.array([mj.jnt_dofadr[jid(n)] for n in CRANE_JOINTS])
        self.swing_qpos = np.array([mj.jnt_qposadr[jid(n)] for n in SWING_JOINTS])
        self.swing_dof = np.array([mj.jnt_dofadr[jid(n)] for n in SWING_JOINTS])
        self.rotator_qpos = int(mj.jnt_qposadr[jid("rotator")])
        self.rotator_dof = int(mj.jnt_dofadr[jid("rotator")])
        self.latch_qpos = int(mj.jnt_qposadr[jid("latch")])
        self.latch_dof = int(mj.jnt_dofadr[jid("latch")])
        self.container_qpos = int(mj.jnt_qposadr[jid("container")])
        self.container_dof = int(mj.jnt_dofadr[jid("container")])
        self.container_body = mj.body("container").id

        self.joint_range = np.array([mj.jnt_range[jid(n)] for n in CRANE_JOINTS])
        self.torque_limit = np.array([mj.actuator(n).ctrlrange[1] for n in CRANE_JOINTS])
        self.rotator_torque_limit = float(mj.actuator("rotator").ctrlrange[1])
        self.latch_torque_limit = float(mj.actuator("latch").ctrlrange[1])
        self.actuator_crane = np.array([mj.actuator(n).id for n in CRANE_JOINTS])
        self.actuator_rotator = mj.actuator("rotator").id
        self.actuator_latch = mj.actuator("latch").id

        # Serial chain for the jnp forward kinematics.
        self.chain = []
        for name in CHAIN_BODIES:
            b = mj.body(name)
            assert b.jntnum[0] == 1, f"chain body {name} must have exactly one joint"
            j = int(b.jntadr[0])
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, b.quat)
            self.chain.append(
                ChainLink(
                    pos=b.pos.copy(),
                    rot=rot.reshape(3, 3),
                    joint_type=int(mj.jnt_type[j]),
                    axis=mj.jnt_axis[j].copy(),
                    anchor=mj.jnt_pos[j].copy(),
                    qpos_adr=int(mj.jnt_qposadr[j]),
                )
            )
        self.column_base = mj.body("column").pos.copy()
        self.tcp_offset = mj.site("tcp").pos.copy()  # in ext4 frame
        self.hook_offset = mj.site("hook_point").pos.copy() + mj.body("du_rotator").pos  # in hanger frame
        self.hook_depth = float(-self.hook_offset[2])  # TCP -> hook crook centre, hanging straight

        # Container geometry
        box = mj.geom("container_box")
        self.container_half = box.size.copy()
        self.container_box_center = box.pos.copy()
        self.roof_height = float(box.pos[2] + box.size[2])
        self.container_nominal_mass = float(mj.body_mass[self.container_body])
        self.container_nominal_inertia = mj.body_inertia[self.container_body].copy()
        self.container_nominal_ipos = mj.body_ipos[self.container_body].copy()

        # Nominal joint inertias (for PID gains) at the comfortable posture with the unit hanging.
        d = mujoco.MjData(mj)
        q = np.asarray(cfg.ik.posture, dtype=float).copy()
        d.qpos[self.crane_qpos] = q
        d.qpos[self.swing_qpos[0]] = q[1] + q[2]
        mujoco.mj_forward(mj, d)
        full_m = np.zeros((mj.nv, mj.nv))
        mujoco.mj_fullM(mj, d, full_m)
        self.nominal_joint_inertia = np.diag(full_m)[self.crane_dof].copy()
        self.rotator_inertia = float(full_m[self.rotator_dof, self.rotator_dof])
        self.latch_inertia = float(full_m[self.latch_dof, self.latch_dof])

        # Equivalent simple-pendulum length of the discharge unit about the cardan:
        # L = I_pivot / (m * l_com) from the swing dof's inertia and the unit's mass/COM distance.
        cardan = mj.body("du_cardan").id
        m_unit = float(mj.body_subtreemass[cardan])
        l_com = float(np.linalg.norm(d.subtree_com[cardan] - d.site("tcp").xpos))
        i_pivot = float(full_m[self.swing_dof[1], self.swing_dof[1]])
        self.unit_mass = m_unit
        self.unit_com_distance = l_com
        self.pendulum_length = i_pivot / (m_unit * l_com)
        self.passive_damping = mj.dof_damping[self.swing_dof].copy()
        self.passive_frictionloss = mj.dof_frictionloss[self.swing_dof].copy()

    # ------------------------------------------------------------------ gains
    def pid_gains(self, cfg: EnvConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        omega = np.asarray(cfg.pid.omega)
        zeta = np.asarray(cfg.pid.zeta)
        inertia = self.nominal_joint_inertia
        kp = inertia * omega**2
        kd = 2.0 * zeta * inertia * omega
        ki = kp * cfg.pid.omega_i
        return kp, kd, ki


# ---------------------------------------------------------------------- jnp kinematics
def _axis_angle(axis: np.ndarray, angle: jax.Array) -> jax.Array:
    """Rotation matrix about a fixed unit axis (Rodrigues)."""
    a = jnp.asarray(axis / np.linalg.norm(axis))
    k = jnp.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return jnp.eye(3) + jnp.sin(angle) * k + (1.0 - jnp.cos(angle)) * (k @ k)


def chain_fk(model: CraneModel, qpos: jax.Array) -> dict[str, jax.Array]:
    """World poses along the crane chain, as MuJoCo computes them.

    Returns ``tcp`` (3,), ``hook`` (3,) (hook crook centre on the unit axis), ``tip_rot`` (3x3, ext4
    frame), ``unit_rot`` (3x3, rotator frame).  ``qpos`` is the full model qpos.
    """
    pos = jnp.zeros(3)
    rot = jnp.eye(3)
    frames = []
    for link in model.chain:
        pos = pos + rot @ jnp.asarray(link.pos)
        rot = rot @ jnp.asarray(link.rot)
        q = qpos[link.qpos_adr]
        if link.joint_type == mujoco.mjtJoint.mjJNT_HINGE:
            anchor_world = pos + rot @ jnp.asarray(link.anchor)
            rot = rot @ _axis_angle(link.axis, q)
            pos = anchor_world - rot @ jnp.asarray(link.anchor)
        elif link.joint_type == mujoco.mjtJoint.mjJNT_SLIDE:
            pos = pos + rot @ jnp.asarray(link.axis) * q
        else:  # pragma: no cover - guarded in CraneModel
            raise ValueError("chain joints must be hinge or slide")
        frames.append((pos, rot))
    tip_pos, tip_rot = frames[6]
    hanger_pos, hanger_rot = frames[8]
    _, unit_rot = frames[9]
    return {
        "tcp": tip_pos + tip_rot @ jnp.asarray(model.tcp_offset),
        "hook": hanger_pos + hanger_rot @ jnp.asarray(model.hook_offset),
        "tip_rot": tip_rot,
        "unit_rot": unit_rot,
    }


def tcp_position(model: CraneModel, q_crane: jax.Array) -> jax.Array:
    """TCP position as a function of the 7 crane joints only (the tool does not move the TCP)."""
    qpos = jnp.zeros(model.nq).at[model.crane_qpos].set(q_crane)
    return chain_fk(model, qpos)["tcp"]


def tcp_jacobian(model: CraneModel, q_crane: jax.Array) -> jax.Array:
    """3x7 positional Jacobian of the TCP with respect to the crane joints."""
    return jax.jacfwd(functools.partial(tcp_position, model))(q_crane)


def swing_state(model: CraneModel, qpos: jax.Array, qvel: jax.Array):
    """Swing of the discharge unit relative to gravity, from the TCP->hook vector v = p_d - p_tcp.

    Returns (theta_xy, theta_dot_xy, angle, tcp, tcp_vel, hook): theta_x = atan2(v_x, -v_z) is the
    tilt of the unit in the world x-z plane (positive: hook displaced towards +x), likewise y;
    ``angle`` = arccos(v.g / |v||g|) is the total angle to the vertical.  Velocities by forward-mode
    differentiation of the chain with qvel (the chain's dofs map one-to-one onto its qpos entries).
    """
    idx = np.array([link.qpos_adr for link in model.chain])

    def points(q_chain):
        qp = qpos.at[idx].set(q_chain)
        fk = chain_fk(model, qp)
        return fk["tcp"], fk["hook"]

    # qpos and qvel indices coincide for this chain (no free/ball joint before it).
    (tcp, hook), (tcp_vel, hook_vel) = jax.jvp(points, (qpos[idx],), (qvel[idx],))
    v = hook - tcp
    vd = hook_vel - tcp_vel
    theta = jnp.stack([jnp.arctan2(v[0], -v[2]), jnp.arctan2(v[1], -v[2])])
    den_x = v[0] ** 2 + v[2] ** 2
    den_y = v[1] ** 2 + v[2] ** 2
    theta_dot = jnp.stack([(vd[0] * (-v[2]) + v[0] * vd[2]) / den_x, (vd[1] * (-v[2]) + v[1] * vd[2]) / den_y])
    angle = swing_angle(v)
    return theta, theta_dot, angle, tcp, tcp_vel, hook


def swing_angle(v: jax.Array) -> jax.Array:
    """Angle between v (TCP -> unit) and gravity (0, 0, -1), in radians."""
    cos = -v[2] / (jnp.linalg.norm(v) + 1e-9)
    return jnp.arccos(jnp.clip(cos, -1.0, 1.0))


def hanging_swing_qpos(q_crane: jax.Array) -> jax.Array:
    """Cardan angles at which the unit hangs straight down (pitch cancels main + outer boom angle)."""
    return jnp.stack([q_crane[1] + q_crane[2], jnp.zeros_like(q_crane[1])])


def pendulum_natural_frequency(length: float) -> float:
    return math.sqrt(GRAVITY / length)
