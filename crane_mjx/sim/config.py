"""Typed configuration of the crane lifting environment.

All quantities SI, angles in radians.  ``EnvConfig`` groups one frozen dataclass per concern; the
presets at the bottom are the supported starting points.  ``validate`` raises ``ConfigError`` with
one readable message before anything is compiled.
"""

from __future__ import annotations

import dataclasses
import math
import os
import pathlib
from typing import Literal

from crane_mjx import fields
from crane_mjx.errors import ConfigError
from crane_mjx.fields import spec

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]  # the checkout (editable install): crane_mjx/sim/config.py
MODEL_DIR = REPO_ROOT / "models"
DEFAULT_MODEL = MODEL_DIR / "loader_crane.xml"

Side = Literal["left", "right", "both"]
Backend = Literal["mjx", "native"]
BACKENDS = ("mjx", "native")


@dataclasses.dataclass(frozen=True)
class JointPIDConfig:
    """Low-level PID of each crane joint on the integrated velocity command.

    Gains are derived per joint from a closed-loop bandwidth ``omega`` (rad/s) and damping ratio
    ``zeta`` with the joint's inertia M_jj at the nominal posture:  Kp = M_jj w^2, Kd = 2 z M_jj w,
    Ki = Kp * omega_i.  Soft gains reproduce the bending/compliance of a large crane (paper, 3.1).
    Order: slew, main boom, outer boom, ext1..ext4.
    """

    omega: tuple[float, ...] = spec((5.0, 6.0, 6.0, 8.0, 8.0, 8.0, 8.0), gt=0, length=7, why="one per crane joint")
    zeta: tuple[float, ...] = spec((0.8, 0.8, 0.8, 0.9, 0.9, 0.9, 0.9), gt=0, length=7, why="one per crane joint")
    omega_i: float = spec(0.5, ge=0)  # integral corner frequency (rad/s): removes steady sag under load slowly
    integral_limit: float = spec(2.0, ge=0)  # |integrator torque| <= integral_limit * torque limit (anti-windup)
    # Joint velocity limits (rad/s, m/s) of the hydraulic valves; the command u is saturated here.
    velocity_limit: tuple[float, ...] = spec(
        (0.30, 0.20, 0.25, 0.30, 0.30, 0.30, 0.30), gt=0, length=7, why="one per crane joint"
    )
    # Rotator and latch of the discharge unit: plain PD to their scheduled angle (bandwidth, rad/s).
    rotator_omega: float = spec(10.0, gt=0)
    latch_omega: float = spec(10.0, gt=0)


@dataclasses.dataclass(frozen=True)
class AdmittanceConfig:
    """Cartesian admittance of the nominal controller (paper, eqs. 2-3), per unit virtual mass."""

    kp: float = spec(3.0, ge=0)  # 1/s^2
    kv: float = spec(2.5, ge=0)  # 1/s
    ki: float = spec(0.1, ge=0)  # 1/s^3
    integral_limit: float = spec(0.2, ge=0)  # |e_i| per axis (m s), anti-windup
    mass: float = spec(1.0, gt=0)  # M_d (normalised: the gains above are accelerations per metre)
    damping: float = spec(0.5, ge=0)  # D_d (1/s)
    stiffness: float = spec(0.0, ge=0)  # K_d on (x_d - x_ref); 0 = x_d only integrates v_d
    v_max: float = spec(0.60, gt=0)  # saturation of |v_d| (m/s)


@dataclasses.dataclass(frozen=True)
class AntiSwingConfig:
    """Pendulum-aware anti-swing (paper, eqs. 4-9)."""

    enabled: bool = True
    weight: float = spec(1.0, ge=0)  # w_s
    omega_n: float | None = spec(None, gt=0)  # desired closed-loop natural frequency (rad/s); None = the pendulum's own
    zeta: float = spec(0.7, ge=0)
    filter_alpha: float = spec(0.3, gt=0, le=1)  # low-pass coefficient alpha of the swing estimates
    pendulum_length: float | None = spec(None, gt=0)  # m; None = equivalent length of the unit derived from the model


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Damped least-squares IK with nullspace posture term (paper, eq. 10)."""

    damping: float = spec(0.05, gt=0)  # lambda of J^+ = J^T (J J^T + lambda^2 I)^-1
    nullspace_gain: float = spec(0.3, ge=0)  # k_ns (1/s)
    # Comfortable posture q_c (slew entry unused: the slew has no posture pull).
    posture: tuple[float, ...] = spec((0.0, 0.55, -0.75, 0.5, 0.5, 0.5, 0.5), length=7, why="one per crane joint")
    posture_weight: tuple[float, ...] = spec(
        (0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0), ge=0, length=7, why="one per crane joint"
    )
    # Reset-time position IK: Gauss-Newton iterations, each a fraction ``step`` of the damped Newton step
    iterations: int = spec(60, ge=1)
    step: float = spec(0.8, gt=0, le=1, why="a fraction of the Newton step")


@dataclasses.dataclass(frozen=True)
class ResidualConfig:
    """How the 7-d residual action enters (paper, 3.2.2 and Fig. 2)."""

    enabled: bool = False
    mode: Literal["add", "blend"] = "add"
    # 'add': u = u_nor + scale * a (a in [-1, 1]^7), only in segment B.
    # 'blend': u = (1 - lam) u_nor + lam * scale_blend * a with lam = lam_max * tanh(err / err_ref).
    scale: tuple[float, ...] = spec(
        (0.02, 0.02, 0.02, 0.03, 0.03, 0.03, 0.03), ge=0, length=7, why="one per crane joint"
    )
    blend_scale: tuple[float, ...] = spec(
        (0.05, 0.05, 0.05, 0.08, 0.08, 0.08, 0.08), ge=0, length=7, why="one per crane joint"
    )
    blend_lambda_max: float = spec(0.5, ge=0, le=1, why="a blend weight")
    blend_error_ref: float = spec(0.05, gt=0)  # m
    segments: tuple[int, ...] = spec((1,), ge=0, le=2)  # segment ids where the residual acts (0=A, 1=B, 2=C)
    # Action space.  'joint' (the paper): a in [-1, 1]^7 are crane joint velocities, scaled by ``scale``.
    # 'tcp' (ours, not the paper): a in [-1, 1]^3 is a TCP velocity tcp_scale * a (m/s) in the world
    # frame, mapped to joint velocities by the nominal IK's damped pseudo-inverse, u_res = J+_lambda (tcp_scale a).
    # Why: the correction the task needs (experiments/diagnostics/lift_bias_residual.txt: lift the hook
    # ~3 cm/s during the insertion) is then one constant output, instead of a function of the joint
    # configuration J+(q) e_z that the policy must learn across the workspace.  Only with mode 'add'.
    space: Literal["joint", "tcp"] = "joint"
    tcp_scale: tuple[float, float, float] = spec(
        (0.05, 0.05, 0.05), ge=0
    )  # m/s per unit action; nominal B speed is 0.08
    # Decision interval (ours, not the paper; 1 = the paper: a new action every control step).  With k > 1
    # the env takes a new action only on control steps 0, k, 2k, ... of an episode and holds it in between,
    # and PPO decides once per k steps (Brax's action_repeat, set from this).  Why: the correction the task
    # needs is a slow bias; white exploration noise at every 20 ms step averages out in the closed loop
    # (the admittance corrects within ~1 s), and the payoff comes seconds later.  Holding an action k steps
    # makes each exploratory deviation k times longer and shortens the horizon in decisions k-fold.
    hold_steps: int = spec(1, ge=1)


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Episode initialisation and reference trajectory (paper, 3.2.2 C)."""

    side: Side = "both"
    # Container centre workspace on the LEFT side (y > 0); the right side mirrors y.
    container_x: tuple[float, float] = spec((-2.0, 2.0), ordered=True)
    container_y: tuple[float, float] = spec((4.5, 7.5), ge=2.5, ordered=True, why="clear of the truck")
    # Yaw of the container relative to "insertion direction points away from the truck".
    container_yaw: tuple[float, float] = spec(
        (-math.radians(20.0), math.radians(20.0)), ge=-math.pi, le=math.pi, ordered=True
    )
    # TCP start: uniform in a cube of this edge, centred this high above the B-start TCP point.
    tcp_cube_edge: float = spec(1.0, ge=0)
    tcp_cube_height: float = spec(1.8, ge=0)
    # Hook geometry relative to the rings (container frame): tip-centre height above the roof,
    # insertion start/end of the hook crook centre along the container's local x.
    hook_height_above_roof: float = 0.045
    insertion_start_x: float = -0.27
    insertion_end_x: float = 0.0
    lift_height: float = spec(1.2, gt=0)  # m of TCP rise in segment C
    approach_descent: float = spec(0.6, ge=0)  # the last metres of A come straight down onto the B start
    # Control points per segment (M = sum) and the proximity switching radius per segment.
    points_per_segment: tuple[int, int, int] = spec((60, 20, 40), ge=2)
    switch_radius: tuple[float, float, float] = spec((0.06, 0.03, 0.05), gt=0)
    # Reference speed along each segment (feed-forward v_ref, m/s).
    segment_speed: tuple[float, float, float] = spec((0.50, 0.08, 0.15), gt=0)
    # Rotator turns the hook beam to the container yaw during A at this rate (rad/s).
    rotator_rate: float = spec(0.3, gt=0)
    latch_open: float = -1.2
    latch_closed: float = 0.0
    latch_rate: float = spec(1.0, gt=0)  # rad/s, closing in segment C


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Weights c_i of the paper's seven reward terms and their shape parameters, plus one term of ours.

    ``cross_track`` is not in the paper and off by default (weight 0 = the paper's reward): a reward-shaping
    option (``--set reward.cross_track=2``) that pays staying on the active segment.  The paper's reward does
    not need it to pay for a lift: a hand-written residual that lifts more (98 % success) earns 13 % more
    episode return under the paper's terms (experiments/diagnostics/reward_of_lift_bias.txt;
    docs/research_log.md has the runs with it on).
    """

    # weights c_i, any finite value: a penalty's sign is in its term (rewards.py), and a negative weight turns a
    # term around (the plumbing check experiments/training_cpu/sanity_immediate_reward pays +sum a^2, smooth = -1)
    target_coarse: float = 1.0
    target_fine: float = 1.0
    tube: float = 0.5
    progress: float = 1.0
    oscillation: float = 0.3
    lifting: float = 5.0
    smooth: float = 0.05
    sigma: float = spec(0.1, gt=0)  # m, distance scale of the target terms
    cross_track: float = 0.0  # ours, off: 1 - tanh(e_perp / sigma_cross), e_perp = distance to the active segment
    sigma_cross: float = spec(0.02, gt=0)  # m, about half the rings' lateral clearance
    lift_height_min: float = 0.5  # z_min of the lifting term (m)


@dataclasses.dataclass(frozen=True)
class TerminationConfig:
    """Paper Table 2 plus time limit and numerical failure."""

    max_reference_distance: float = spec(0.6, gt=0)  # d_max (m)
    tube_radius: float = spec(0.2, gt=0)  # r (m)
    max_tube_violations: int = spec(100, ge=1)  # n (control steps outside the tube)
    max_swing: float = spec(math.radians(25.0), gt=0, le=math.pi)  # theta_max (rad)
    episode_steps: int = spec(1300, ge=1)  # time limit in control steps
    max_joint_speed: float = spec(50.0, gt=0)  # |qvel| beyond this is numerical blow-up (rad/s, m/s)


@dataclasses.dataclass(frozen=True)
class RandomizationConfig:
    """Domain randomisation, re-sampled at every reset (paper, 3.2.2 C).

    One scale range for all *scaled* quantities (actuator stiffness and damping per joint, passive
    joint damping and friction, nominal-controller gain scale): evaluation groups
    [0.1, 0.49], [0.5, 1.5], [1.51, 2.0].  Container mass and centre of mass have their own ranges.
    """

    enabled: bool = True
    scale_range: tuple[float, float] = spec((0.5, 1.5), gt=0, ordered=True, why="a zero gain is no crane")
    container_mass: tuple[float, float] = spec((100.0, 700.0), ge=1, ordered=True)  # kg
    com_offset_xy: float = spec(0.10, ge=0)  # m, uniform in [-a, a] for x and y
    com_height: tuple[float, float] = spec((0.6, 1.0), ge=0, ordered=True)  # m above the bottom face


ActuatorModel = Literal["pid", "hydraulic"]


@dataclasses.dataclass(frozen=True)
class ActuatorConfig:
    """How a joint velocity command becomes joint motion (``crane_mjx.sim.hydraulics``).

    ``pid``: the paper's ideal joint controllers, the command is what the joint PID follows. ``hydraulic``: a
    proportional valve per function and one pump between the command and the PID (delay, spool lag, deadband,
    load-dependent speed, shared pump flow). Values for a loader crane of this class (15-25 t m lifting moment,
    one 70-110 L/min pump, load-sensing flow-sharing valve block); the reasons are in models/README.md.
    Order of the per-joint values: slew, main boom, outer boom, ext1..ext4.
    """

    model: ActuatorModel = "pid"
    delay_steps: int = spec(2, ge=0, le=50)  # control steps from command to spool (2 = 40 ms)
    spool_time_constant: float = spec(0.08, gt=0)  # s, first-order lag of a proportional valve's spool
    spool_time_constant_range: tuple[float, float] = spec((0.75, 1.5), gt=0, ordered=True)  # x the above, per episode
    deadband: float = spec(0.05, ge=0, lt=1)  # fraction of the spool stroke without flow (no randomisation)
    deadband_range: tuple[float, float] = spec((0.03, 0.08), ge=0, lt=1, ordered=True)  # per episode and joint
    # False: the load takes nothing from the speed (an ablation switch; the other effects are turned off by
    # their values: delay_steps 0, a spool time constant far below the control step, deadband 0, a large pump)
    load_dependent_speed: bool = True
    pump_flow: float = spec(90.0, gt=0)  # L/min (no randomisation)
    pump_flow_range: tuple[float, float] = spec((70.0, 110.0), gt=0, ordered=True)  # L/min, per episode
    # L/min each function takes at full speed: together 250 L/min, so the pump drives about a third of them at once
    full_flow: tuple[float, ...] = spec(
        (25.0, 60.0, 45.0, 30.0, 30.0, 30.0, 30.0), gt=0, length=7, why="one per crane joint"
    )


@dataclasses.dataclass(frozen=True)
class PerceptionConfig:
    """The container pose as a perception system reports it (``crane_mjx.sim.perception``); off = the exact pose.

    Levels for a loader crane's container detection from a boom- or cab-mounted camera or lidar at 5-8 m
    range: a few centimetres of systematic error (calibration of sensor to crane base, the container's
    corners) and about a centimetre of frame-to-frame jitter; the height is known better (the container stands
    on the ground plane); 0.1 s from exposure to the controller (a 10 Hz detection pipeline). ``--set
    perception.enabled=true`` uses them; scale them for a robustness curve.
    """

    enabled: bool = False
    position_bias_std: float = spec(0.03, ge=0)  # m, per episode, x and y each
    height_bias_std: float = spec(0.01, ge=0)  # m, per episode
    yaw_bias_std: float = spec(math.radians(2.0), ge=0)  # rad, per episode
    position_noise_std: float = spec(0.01, ge=0)  # m, per control step, x and y each
    height_noise_std: float = spec(0.005, ge=0)  # m, per control step
    yaw_noise_std: float = spec(math.radians(0.5), ge=0)  # rad, per control step
    latency_steps: int = spec(5, ge=0, le=100)  # control steps between a measurement and its use (5 = 0.1 s)


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """The whole environment: model, rates and every sub-config; dotted names (``task.side``) address its
    fields from the command line (``--set``) and in :func:`replace`."""

    model_path: str = str(DEFAULT_MODEL)
    # physics engine (crane_mjx.sim.physics): 'mjx' (MuJoCo XLA inside the jitted step; GPU and CPU) or
    # 'native' (MuJoCo C on the host through a callback; CPU, several times faster there)
    backend: Backend = "mjx"
    control_dt: float = spec(0.02, gt=0)  # s: 50 Hz
    physics_substeps: int = spec(4, ge=1)  # physics dt = control_dt / substeps (the MJCF timestep is overridden)
    pid: JointPIDConfig = JointPIDConfig()
    admittance: AdmittanceConfig = AdmittanceConfig()
    antiswing: AntiSwingConfig = AntiSwingConfig()
    ik: IKConfig = IKConfig()
    residual: ResidualConfig = ResidualConfig()
    task: TaskConfig = TaskConfig()
    reward: RewardConfig = RewardConfig()
    termination: TerminationConfig = TerminationConfig()
    randomization: RandomizationConfig = RandomizationConfig()
    perception: PerceptionConfig = PerceptionConfig()
    actuator: ActuatorConfig = ActuatorConfig()

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.physics_substeps

    @property
    def num_control_points(self) -> int:
        return sum(self.task.points_per_segment)


def _require(cond: bool, message: str, key: str | None = None) -> None:
    if not cond:
        raise ConfigError(message, key=key)


def native_threads() -> int:
    """Threads of the native back-end's pool: ``CRANE_MJX_NATIVE_THREADS``, else every core."""
    raw = os.environ.get("CRANE_MJX_NATIVE_THREADS", "").strip()
    if not raw:
        return os.cpu_count() or 1
    if not raw.isdigit() or int(raw) < 1:
        raise ConfigError(f"CRANE_MJX_NATIVE_THREADS must be a positive integer, got {raw!r}")
    return int(raw)


def validate(cfg: EnvConfig) -> EnvConfig:
    """Check every value before anything is compiled; returns cfg for chaining.

    Each field's type and range come from its definition above (``crane_mjx.fields``); what follows are
    the checks that relate several fields."""
    fields.check(cfg)
    _require(
        pathlib.Path(cfg.model_path).is_file(), f"model_path: model file not found: {cfg.model_path}", "model_path"
    )
    if cfg.backend == "native":
        native_threads()  # a bad CRANE_MJX_NATIVE_THREADS is one line here, not a traceback at env construction
    _require(
        cfg.physics_dt <= 0.01,
        f"physics dt {cfg.physics_dt:.4f} s (control_dt / physics_substeps) is too "
        "coarse for stable contacts (<= 0.01)",
        "physics_substeps",
    )
    r = cfg.residual
    _require(r.space == "joint" or r.mode == "add", "residual.space 'tcp' needs residual.mode 'add'", "residual.mode")
    t = cfg.task
    _require(
        t.insertion_start_x < t.insertion_end_x,
        "task.insertion_start_x must be below task.insertion_end_x "
        f"(the hooks move along +x into the rings), got {t.insertion_start_x} and {t.insertion_end_x}",
        "task.insertion_start_x",
    )
    return cfg


# ---- presets -------------------------------------------------------------------------------
def tracking_only() -> EnvConfig:
    """Ablation (i): admittance tracking + IK, no anti-swing, no residual."""
    return EnvConfig(antiswing=AntiSwingConfig(enabled=False))


def tracking_antiswing() -> EnvConfig:
    """Ablation (iii): tracking + anti-swing, no residual."""
    return EnvConfig()


def tracking_rrl() -> EnvConfig:
    """Ablation (ii): tracking + residual."""
    return EnvConfig(antiswing=AntiSwingConfig(enabled=False), residual=ResidualConfig(enabled=True))


def tracking_antiswing_rrl() -> EnvConfig:
    """Ablation (iv), the full system: tracking + anti-swing + residual."""
    return EnvConfig(residual=ResidualConfig(enabled=True))


PRESETS = {
    "tracking": tracking_only,
    "tracking_antiswing": tracking_antiswing,
    "tracking_rrl": tracking_rrl,
    "tracking_antiswing_rrl": tracking_antiswing_rrl,
}

SCALE_GROUPS = {
    "scale_0.1_0.49": (0.1, 0.49),
    "scale_0.5_1.5": (0.5, 1.5),
    "scale_1.51_2.0": (1.51, 2.0),
}


def action_size(residual: ResidualConfig) -> int:
    """Size of the policy's action: 7 crane joint velocities, or 3 TCP velocity components."""
    return 3 if residual.space == "tcp" else 7
