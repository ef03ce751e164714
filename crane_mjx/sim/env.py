"""Pure-functional environment of the container-lifting task: ``reset(key)``, ``step(state, a)``.

One control step (50 Hz by default):
  1. proximity switching of the active control point (trajectory.advance)
  2. nominal controller: admittance (+ anti-swing) -> desired TCP velocity -> DLS IK -> u_nor
  3. residual: u = u_nor + u_res in the configured segments (default: B only)
  4. ``physics_substeps`` physics steps, each with the joint PIDs recomputing torques from the current state
     (the engine behind ``crane_mjx.sim.physics``: MJX, or MuJoCo C through a host callback)
  5. new kinematics, reward terms, terminations, observation

Everything per episode (container pose, reference, domain-randomised parameters, controller and filter
states, histories) lives in ``State.task``; nothing is cached across resets.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
from flax import struct

from crane_mjx.sim import controller as ctl
from crane_mjx.sim import (
    hydraulics,
    observations,
    perception,
    physics,
    randomize,
    rewards,
    terminations,
    trajectory,
)
from crane_mjx.sim.config import EnvConfig, action_size, validate
from crane_mjx.sim.context import StepContext
from crane_mjx.sim.ik import solve_position_ik
from crane_mjx.sim.model import (
    CraneModel,
    hanging_swing_qpos,
    pendulum_natural_frequency,
    swing_state,
    tcp_jacobian,
)

SUCCESS_HEIGHT = 0.5  # m, z^c > 0.5 as in the paper
SUCCESS_MAX_TILT = math.radians(10.0)  # and lifted level, i.e. on both rings


Kinematics = ctl.Kinematics  # what the controllers read of the crane (defined beside them)


@struct.dataclass
class TaskState:
    points: jax.Array  # (M + 1, 3) reference; points[0] = initial TCP
    segment_ids: jax.Array  # (M + 1,)
    reached: jax.Array  # () int
    step: jax.Array  # () int
    container_yaw: jax.Array  # () yaw the rotator turns to: the container's, or its perceived one (perception)
    side: jax.Array  # () +1 left, -1 right
    params: randomize.EpisodeParams
    nominal: ctl.NominalState
    pid: ctl.JointPIDState
    rotator_target: jax.Array  # ()
    latch_target: jax.Array  # ()
    tube_violations: jax.Array  # () int
    history: observations.ObsHistory
    prev_u_nor: jax.Array  # (7,)
    prev_action: jax.Array  # (7,) the residual policy's previous action, clipped to [-1, 1]
    kin: Kinematics
    success: jax.Array  # () bool, sticky
    lift_step: jax.Array  # () int, first control step of segment C (-1 before)
    perception: perception.PerceptionState  # the container pose the controller is told (crane_mjx.sim.perception)
    hydraulics: hydraulics.HydraulicState  # valves and pump (actuator.model "hydraulic"; at rest otherwise)


@struct.dataclass
class State:
    data: object  # the physics back-end's state: mjx.Data ('mjx') or physics.NativeData ('native')
    obs: jax.Array
    reward: jax.Array
    done: jax.Array
    metrics: dict
    task: TaskState
    info: dict = struct.field(default_factory=dict)


PRIVILEGED_FEATURES = (
    "container_height",
    "container_tilt",
    "container_minus_hook_x",
    "container_minus_hook_y",
    "container_minus_hook_z",
    "container_velocity_z",
    "segment_a",
    "segment_b",
    "segment_c",
    "progress",
)
# the episode's randomised parameters (randomize.EpisodeParams) in the order a critic reads them
# (``ppo.network.critic_episode_params``; ``episode_param_observation``)
EPISODE_PARAM_FEATURES = (
    ("container_mass",)
    + tuple(f"container_com_{a}" for a in "xyz")
    + tuple(f"kp_scale_{j}" for j in range(7))
    + tuple(f"kd_scale_{j}" for j in range(7))
    + tuple(f"passive_damping_scale_{j}" for j in range(2))
    + tuple(f"passive_friction_scale_{j}" for j in range(2))
    + ("gain_scale",)
)
METRIC_KEYS = (
    [f"reward/{k}" for k in rewards.TERMS]
    + [f"termination/{k}" for k in terminations.TERMS]
    + [
        "tracking_error",
        "tube_delta",
        "swing_angle",
        "container_height",
        "container_tilt",
        "segment",
        "progress",
        "success",
        "success_at_done",
        "residual_applied",
        "residual_tcp_vz",
    ]
)


class CraneLiftEnv:
    """The task of the paper, section 3, for one env; vmap ``reset``/``step`` for batches."""

    observation_size = observations.OBS_SIZE

    @property
    def action_size(self) -> int:
        return action_size(self.cfg.residual)

    def __init__(self, cfg: EnvConfig | None = None):
        self.cfg = validate(cfg or EnvConfig())
        self.model = CraneModel(self.cfg)
        self.mjx_model = self.model.mjx_model
        self.physics = physics.make(self.cfg.backend, self.model)
        kp, kd, ki = self.model.pid_gains(self.cfg)
        self._kp, self._kd, self._ki = (jnp.asarray(g, jnp.float32) for g in (kp, kd, ki))
        sw = self.cfg.antiswing
        self.pendulum_length = sw.pendulum_length or self.model.pendulum_length
        self.omega_n = sw.omega_n or pendulum_natural_frequency(self.pendulum_length)
        self.k_theta, self.k_omega = ctl.antiswing_gains(self.pendulum_length, self.omega_n, sw.zeta)
        self.nominal_controller = ctl.NominalController(
            admittance=self.cfg.admittance,
            antiswing=sw,
            ik=self.cfg.ik,
            k_theta=self.k_theta,
            k_omega=self.k_omega,
            dt=self.cfg.control_dt,
        )
        self.num_points = self.cfg.num_control_points
        m = self.model
        self._rot_kp = m.rotator_inertia * self.cfg.pid.rotator_omega**2
        self._rot_kd = 2.0 * m.rotator_inertia * self.cfg.pid.rotator_omega
        self._latch_kp = m.latch_inertia * self.cfg.pid.latch_omega**2
        self._latch_kd = 2.0 * m.latch_inertia * self.cfg.pid.latch_omega

    # ------------------------------------------------------------------ reset
    def reset(self, key) -> State:
        """New episode; the side follows ``cfg.task.side`` ('both': left or right at random)."""
        k_side, k_rest = jax.random.split(key)
        side = {"left": 1.0, "right": -1.0}.get(self.cfg.task.side)
        if side is None:
            side = jnp.where(jax.random.bernoulli(k_side), 1.0, -1.0)
        return self.reset_side(k_rest, side)

    def reset_side(self, key, side, scale_range=None) -> State:
        """New episode with the container on a given side (+1 left of the truck, -1 right).

        ``scale_range`` (a (2,) array, may be traced) overrides ``cfg.randomization.scale_range``: one
        compiled reset then serves every scale group of an evaluation sweep."""
        cfg, m = self.cfg, self.model
        k_pose, k_tcp, k_par = jax.random.split(key, 3)
        side = jnp.asarray(side, jnp.float32)
        c_pos, c_yaw = trajectory.sample_container_pose(k_pose, cfg.task, side)
        b0, b1, c1 = trajectory.segment_endpoints(c_pos, c_yaw, m.roof_height, m.hook_depth, cfg.task)
        true_pose = perception.pose_vector(c_pos, c_yaw)
        if cfg.perception.enabled:  # a key of its own: every other draw of the episode stays as without perception
            perceived = perception.init(jax.random.fold_in(key, 0x5E7), cfg.perception, true_pose)
        else:
            perceived = perception.disabled(cfg.perception, true_pose)
        edge = cfg.task.tcp_cube_edge
        p0_target = (
            b0
            + jnp.array([0.0, 0.0, cfg.task.tcp_cube_height])
            + jax.random.uniform(k_tcp, (3,), minval=-edge / 2, maxval=edge / 2)
        )
        q0, _ = solve_position_ik(m, p0_target, cfg.ik)
        params = randomize.sample_params(k_par, m, cfg.randomization, scale_range)

        qpos = jnp.zeros(m.nq)
        qpos = qpos.at[m.crane_qpos].set(q0)
        qpos = qpos.at[m.swing_qpos].set(hanging_swing_qpos(q0))
        qpos = qpos.at[m.latch_qpos].set(cfg.task.latch_open)
        half_yaw = 0.5 * c_yaw
        qpos = qpos.at[m.container_qpos : m.container_qpos + 7].set(
            jnp.concatenate([c_pos, jnp.array([jnp.cos(half_yaw), 0.0, 0.0, jnp.sin(half_yaw)])])
        )
        data, bias = self.physics.start(self.physics.episode_model(params), qpos)

        kin = self._kinematics(data)
        if cfg.perception.enabled:  # the start pose is the true one; the reference is built from the perceived pose
            b0, b1, c1 = self._endpoints(perceived.perceived)
            c_yaw = perceived.perceived[3]
        points, seg_ids = trajectory.build_reference(kin.tcp, b0, b1, c1, cfg.task)
        _, _, ki = self.joint_pid_gains(params)
        # Integrators start holding the crane's own weight, so the crane does not sag at t = 0.
        gravity = bias[m.crane_dof]
        pid = ctl.JointPIDState(q_ref=q0, integral=gravity / ki)
        active = trajectory.active_index(jnp.int32(0), self.num_points)
        hist = observations.init_history(q0, jnp.zeros(7), qpos[m.swing_qpos], jnp.zeros(2), points[active] - kin.tcp)
        delta = trajectory.tube_delta(kin.tcp, points[active - 1], points[active], cfg.termination.tube_radius)
        task = TaskState(
            points=points,
            segment_ids=seg_ids,
            reached=jnp.int32(0),
            step=jnp.int32(0),
            container_yaw=c_yaw,
            side=side,
            params=params,
            nominal=ctl.nominal_init(kin.tcp),
            pid=pid,
            rotator_target=jnp.float32(0.0),
            latch_target=jnp.float32(cfg.task.latch_open),
            tube_violations=jnp.int32(0),
            history=hist,
            prev_u_nor=jnp.zeros(7),
            prev_action=jnp.zeros(7),
            kin=kin,
            success=jnp.bool_(False),
            lift_step=jnp.int32(-1),
            perception=perceived,
            # valve and pump parameters from a key of their own (the other draws stay those of the ideal actuators)
            hydraulics=hydraulics.init(
                jax.random.fold_in(key, 0x4D1),
                cfg.actuator,
                randomize=cfg.actuator.model == "hydraulic" and cfg.randomization.enabled,
            ),
        )
        obs = observations.build(hist, delta, task.prev_u_nor, task.prev_action)
        metrics = {k: jnp.float32(0.0) for k in METRIC_KEYS}
        return State(data=data, obs=obs, reward=jnp.float32(0.0), done=jnp.bool_(False), metrics=metrics, task=task)

    # ------------------------------------------------------------------ step
    def step(self, state: State, action) -> State:
        """One control step: the reference, the nominal controller, the residual, the joint PIDs over the
        physics substeps, then reward, termination and observation of the new state (the paper, section 3)."""
        cfg, m, task = self.cfg, self.model, state.task
        q = state.data.qpos[m.crane_qpos]
        if cfg.perception.enabled:  # the container pose as perceived: the reference is re-planned from it
            task = self._perceive(task, state.data)
        reached, active = self._advance_reference(task)
        target = self._reference_target(task, reached, active)
        segment = task.segment_ids[active]
        jac = tcp_jacobian(m, q)
        u_nor, nominal = ctl.nominal_velocity(
            self.nominal_controller, task.nominal, task.kin, q, jac, target, task.params.gain_scale
        )
        gains = self.joint_pid_gains(task.params)
        u, u_res, a, hyd = self._joint_velocity_command(task, action, u_nor, segment, target.point, jac, gains)
        rotator_target, latch_target = self._discharge_unit_targets(task, q, segment)
        data, pid = self._simulate(state.data, task, u, gains, rotator_target, latch_target)
        unstable = terminations.physics_unstable(data.qpos, data.qvel, data.qacc_warmstart, cfg.termination)
        data = self.physics.keep_state(unstable, state.data, data)  # a failed step keeps the previous state
        kin = self._kinematics(data)
        ctx, tilt = self._step_context(task, data, kin, reached, active, a, unstable)
        reward, terms = rewards.compute(ctx, cfg.reward, cfg.termination)
        flags, done = terminations.compute(ctx, cfg.termination)
        reward = jnp.where(jnp.isfinite(reward), reward, 0.0)
        lifted = jnp.logical_and(ctx.container_height > SUCCESS_HEIGHT, tilt < SUCCESS_MAX_TILT)
        success = jnp.logical_or(task.success, lifted)
        lift_step = jnp.where((task.lift_step < 0) & (segment == trajectory.SEGMENT_C), task.step, task.lift_step)
        history = self._push_history(task.history, data, target.point - kin.tcp)
        obs = observations.build(history, ctx.tube_delta, u_nor, a)
        obs = jnp.where(jnp.isfinite(obs), obs, 0.0)
        metrics = self._step_metrics(ctx, terms, flags, tilt, segment, success, done, u_res, jac)
        new_task = task.replace(
            reached=reached,
            step=ctx.step,
            nominal=nominal,
            pid=pid,
            rotator_target=rotator_target,
            latch_target=latch_target,
            tube_violations=ctx.tube_violations,
            history=history,
            prev_u_nor=u_nor,
            prev_action=a,
            kin=kin,
            success=success,
            lift_step=lift_step,
            hydraulics=hyd,
        )
        return State(data=data, obs=obs, reward=reward, done=done, metrics=metrics, task=new_task, info=state.info)

    # ------------------------------------------------------------------ the pieces of a step
    def _reference_target(self, task, reached, active) -> ctl.ReferenceTarget:
        """The active reference point, its velocity and the active segment's direction."""
        velocity = trajectory.reference_velocity(
            task.points, task.segment_ids, active, reached, self.cfg.task.segment_speed
        )
        direction = trajectory.segment_direction(task.points, active)
        return ctl.ReferenceTarget(point=task.points[active], velocity=velocity, direction=direction)

    def _joint_velocity_command(self, task, action, u_nor, segment, x_ref, jac, gains):
        """(u, u_res, the clipped action in its 7-slot, the hydraulic state): the nominal joint velocities with
        the residual (a new action only every ``residual.hold_steps`` control steps), limited to the joints'
        velocity limits, then through the valves and pump when ``actuator.model`` is 'hydraulic'."""
        cfg = self.cfg
        k = cfg.residual.hold_steps
        if k > 1:
            action = jnp.where(task.step % k == 0, action, task.prev_action[: self.action_size])
        u, u_res, a = self._apply_residual(u_nor, action, segment, task.kin, x_ref, jac)
        v_lim = jnp.asarray(cfg.pid.velocity_limit)
        u = jnp.clip(u, -v_lim, v_lim)
        hyd = task.hydraulics
        if cfg.actuator.model == "hydraulic":
            _, _, ki = gains
            torque_limit = jnp.asarray(self.model.torque_limit)
            hyd, u = hydraulics.step(hyd, u, v_lim, ki * task.pid.integral, torque_limit, cfg.actuator, cfg.control_dt)
        return u, u_res, a, hyd

    def _discharge_unit_targets(self, task, q, segment):
        """(rotator, latch) position targets: the rotator turns to the container's yaw and the latch closes
        during the lift (segment C), each rate-limited."""
        t, dt = self.cfg.task, self.cfg.control_dt
        yaw_err = ctl.wrap_angle(task.container_yaw - q[0])
        rotator_target = ctl.rate_limit(task.rotator_target, yaw_err, t.rotator_rate * dt)
        latch_goal = jnp.where(segment == trajectory.SEGMENT_C, t.latch_closed, t.latch_open)
        latch_target = ctl.rate_limit(task.latch_target, latch_goal, t.latch_rate * dt)
        return rotator_target, latch_target

    def _simulate(self, data, task, u, gains, rotator_target, latch_target):
        """The physics substeps of one control step with the joint PIDs (crane) and PD loops (rotator, latch)
        at the physics rate; returns (data, the joint PIDs' state)."""
        cfg, m = self.cfg, self.model
        model_ep = self.physics.episode_model(task.params)
        kp, kd, ki = gains
        torque_limit = jnp.asarray(m.torque_limit)
        joint_range = jnp.asarray(m.joint_range)

        def substep(carry, _):
            data, pid = carry
            qs = data.qpos[m.crane_qpos]
            qds = data.qvel[m.crane_dof]
            tau = ctl.joint_pid_torque(pid, qs, qds, u, kp, kd, ki, torque_limit)
            tau_rot = ctl.pd_torque(
                data.qpos[m.rotator_qpos],
                data.qvel[m.rotator_dof],
                rotator_target,
                self._rot_kp,
                self._rot_kd,
                m.rotator_torque_limit,
            )
            tau_latch = ctl.pd_torque(
                data.qpos[m.latch_qpos],
                data.qvel[m.latch_dof],
                latch_target,
                self._latch_kp,
                self._latch_kd,
                m.latch_torque_limit,
            )
            ctrl = jnp.zeros(m.nu).at[m.actuator_crane].set(tau)
            ctrl = ctrl.at[m.actuator_rotator].set(tau_rot).at[m.actuator_latch].set(tau_latch)
            pid = ctl.joint_pid_advance(
                pid, qs, u, cfg.physics_dt, joint_range, ki, torque_limit, cfg.pid.integral_limit
            )
            data = self.physics.step(model_ep, data, ctrl)
            return (data, pid), None

        (data, pid), _ = jax.lax.scan(substep, (data, task.pid), None, length=cfg.physics_substeps)
        return data, pid

    def _step_context(self, task, data, kin, reached, active, residual, unstable):
        """What the reward and termination terms read of the new state (``StepContext``), and the container's
        tilt."""
        x_ref, p_prev = task.points[active], task.points[active - 1]
        delta = trajectory.tube_delta(kin.tcp, p_prev, x_ref, self.cfg.termination.tube_radius)
        height, tilt = self.container_height_tilt(data)
        ctx = StepContext(
            tcp=kin.tcp,
            hook=kin.hook,
            ref=x_ref,
            ref_prev=p_prev,
            reached=reached,
            num_points=self.num_points,
            tube_delta=delta,
            tracking_error=trajectory.distance_to_line(kin.tcp, p_prev, x_ref),
            swing=kin.swing,
            container_height=height,
            residual=residual,
            tube_violations=task.tube_violations + (delta < 0).astype(jnp.int32),
            step=task.step + 1,
            unstable=unstable,
        )
        return ctx, tilt

    def _push_history(self, history, data, ref_minus_tcp):
        """The observation's history with the new joint and swing state (the paper's Table 1)."""
        m = self.model
        return observations.push(
            history,
            data.qpos[m.crane_qpos],
            data.qvel[m.crane_dof],
            data.qpos[m.swing_qpos],
            data.qvel[m.swing_dof],
            ref_minus_tcp,
        )

    def _step_metrics(self, ctx, terms, flags, tilt, segment, success, done, u_res, jac) -> dict:
        """One step's metrics (METRIC_KEYS): reward terms, termination flags, tracking and task quantities."""
        metrics = {f"reward/{k}": v for k, v in terms.items()}
        metrics.update({f"termination/{k}": v.astype(jnp.float32) for k, v in flags.items()})
        metrics.update(
            {
                "tracking_error": ctx.tracking_error,
                "tube_delta": ctx.tube_delta,
                "swing_angle": ctx.swing,
                "container_height": ctx.container_height,
                "container_tilt": tilt,
                "segment": segment.astype(jnp.float32),
                "progress": terms["progress"],
                "success": success.astype(jnp.float32),
                # 1 only on the step an episode ends successfully: its episode sum is the success flag
                "success_at_done": jnp.logical_and(success, done).astype(jnp.float32),
                "residual_applied": jnp.any(u_res != 0).astype(jnp.float32),
                # vertical TCP velocity (m/s) the residual commands, J u_res: whether a policy learns the lift
                # that the insertion needs (scripted.lift_bias adds +0.03 m/s in B); its episode sum divided by
                # residual_applied's is the mean over the residual's steps
                "residual_tcp_vz": (jac @ u_res)[2],
            }
        )
        return metrics

    # ------------------------------------------------------------------ helpers
    def _endpoints(self, pose):
        """Segment end points (B start, B end, C end) for a container pose vector (x, y, z, yaw)."""
        return trajectory.segment_endpoints(
            pose[:3], pose[3], self.model.roof_height, self.model.hook_depth, self.cfg.task
        )

    def container_pose(self, data) -> jax.Array:
        """The container's true pose (x, y, z, yaw) in the physics state."""
        c = self.model.container_qpos
        yaw = trajectory.quaternion_yaw([data.qpos[c + 3 + i] for i in range(4)])
        return perception.pose_vector(data.qpos[c : c + 3], yaw)

    def _perceive(self, task, data):
        """A new measurement of the container (until the lift starts), the reference rebuilt from the perceived
        pose (the approach from the start TCP, points[0], included), the rotator's target yaw."""
        perceived = perception.observe(
            task.perception, self.cfg.perception, self.container_pose(data), task.lift_step < 0
        )
        points, _ = trajectory.build_reference(task.points[0], *self._endpoints(perceived.perceived), self.cfg.task)
        return task.replace(points=points, container_yaw=perceived.perceived[3], perception=perceived)

    def joint_pid_gains(self, params) -> tuple[jax.Array, jax.Array, jax.Array]:
        """(Kp, Kd, Ki) of the joint PIDs in an episode: the nominal gains times its randomised scales (Ki scales
        with Kp: the integrator's time constant stays)."""
        return self._kp * params.kp_scale, self._kd * params.kd_scale, self._ki * params.kp_scale

    def _apply_residual(self, u_nor, action, segment, kin, x_ref, jac):
        """(u, u_res applied, clipped raw action padded to 7 with zeros) per ResidualConfig."""
        r = self.cfg.residual
        a = jnp.clip(jnp.asarray(action, jnp.float32), -1.0, 1.0)
        a7 = jnp.zeros(7).at[: a.shape[0]].set(a)  # the observation's and the smoothness term's fixed slot
        if not r.enabled:
            return u_nor, jnp.zeros(7), a7
        active = jnp.any(jnp.asarray(r.segments) == segment)
        if r.space == "tcp":
            v_res = jnp.asarray(r.tcp_scale) * a
            u_res = jnp.where(active, ctl.dls_pinv(jac, self.cfg.ik.damping) @ v_res, 0.0)
            return u_nor + u_res, u_res, a7
        a = a7
        if r.mode == "add":
            u_res = jnp.where(active, jnp.asarray(r.scale) * a, 0.0)
            return u_nor + u_res, u_res, a
        err = jnp.linalg.norm(x_ref - kin.tcp)
        lam = jnp.where(active, r.blend_lambda_max * jnp.tanh(err / r.blend_error_ref), 0.0)
        u = (1.0 - lam) * u_nor + lam * jnp.asarray(r.blend_scale) * a
        return u, u - u_nor, a

    def _advance_reference(self, task):
        """(control points reached, index of the active one) at the start of a step from ``task``."""
        reached = trajectory.advance(
            task.reached, task.kin.tcp, task.points, task.segment_ids, self.cfg.task.switch_radius
        )
        return reached, trajectory.active_index(reached, self.num_points)

    def residual_active_next(self, task) -> jax.Array:
        """Whether the next ``step`` from this task state applies the residual (its segment is one of
        residual.segments): the same reference advance that ``step`` does first."""
        _, active = self._advance_reference(task)
        segment = task.segment_ids[active]
        return jnp.logical_and(self.cfg.residual.enabled, jnp.any(jnp.asarray(self.cfg.residual.segments) == segment))

    def privileged_observation(self, data, task) -> jax.Array:
        """Critic-only features (asymmetric actor-critic, ``ppo.network.privileged_critic``), in the order
        of PRIVILEGED_FEATURES.  The policy's observation (the paper's Table 1) has no container state,
        so whether the hooks caught the rings shows only once the load reaches the crane, seconds into
        the lift; a value function that sees the container can credit the insertion in B right away."""
        m = self.model
        height, tilt = self.container_height_tilt(data)
        rel = data.qpos[m.container_qpos : m.container_qpos + 3] - task.kin.hook
        vz = data.qvel[m.container_dof + 2]  # free joint: linear velocity first, world frame
        active = trajectory.active_index(task.reached, self.num_points)
        segment = jax.nn.one_hot(task.segment_ids[active], 3)
        progress = task.reached.astype(jnp.float32) / self.num_points
        return jnp.concatenate([jnp.stack([height, tilt]), rel, vz[None], segment, progress[None]])

    def episode_param_observation(self, task) -> jax.Array:
        """The episode's randomised parameters in the order of EPISODE_PARAM_FEATURES, for a critic
        (``ppo.network.critic_episode_params``).  They decide how far the TCP sags under the load and how
        hard the container is to lift, which the policy's observation shows only through their effects."""
        p = task.params
        return jnp.concatenate(
            [
                jnp.atleast_1d(p.container_mass),
                p.container_com,
                p.kp_scale,
                p.kd_scale,
                p.passive_damping_scale,
                p.passive_friction_scale,
                jnp.atleast_1d(p.gain_scale),
            ]
        ).astype(jnp.float32)

    def _kinematics(self, data) -> Kinematics:
        theta, theta_dot, swing, tcp, tcp_vel, hook = swing_state(self.model, data.qpos, data.qvel)
        return Kinematics(tcp=tcp, tcp_vel=tcp_vel, hook=hook, theta=theta, theta_dot=theta_dot, swing=swing)

    def container_height_tilt(self, data):
        """z^c = height of the container's lowest bottom corner above the ground; tilt to vertical."""
        m = self.model
        pos = data.qpos[m.container_qpos : m.container_qpos + 3]
        quat = data.qpos[m.container_qpos + 3 : m.container_qpos + 7]
        rot = quat_to_mat(quat)
        hx, hy = m.container_half[0], m.container_half[1]
        corners = jnp.array([[sx * hx, sy * hy, 0.0] for sx in (-1, 1) for sy in (-1, 1)])
        z = pos[2] + corners @ rot[2]
        tilt = jnp.arccos(jnp.clip(rot[2, 2], -1.0, 1.0))
        return jnp.min(z), tilt


def quat_to_mat(q):
    w, x, y, z = q / (jnp.linalg.norm(q) + 1e-12)
    return jnp.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
