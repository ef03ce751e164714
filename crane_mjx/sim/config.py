"""Typed configuration of the crane lifting environment.

All quantities SI, angles in radians.  ``EnvConfig`` groups one frozen dataclass per concern; the
presets at the bottom are the supported starting points.  ``validate`` raises ``ConfigError`` with
one readable message before anything is compiled.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Literal

REPO_ROOT = pathlib.Path(__file__).resolve().parents[2]  # the checkout (editable install): crane_mjx/sim/config.py
MODEL_DIR = REPO_ROOT / "models"
DEFAULT_MODEL = MODEL_DIR / "loader_crane.xml"

Side = Literal["left", "right", "both"]
Backend = Literal["mjx", "native"]
BACKENDS = ("mjx", "native")


class ConfigError(ValueError):
    """A configuration value is out of range; the message says which and why."""


@dataclasses.dataclass(frozen=True)
class JointPIDConfig:
    """Low-level PID of each crane joint on the integrated velocity command.

    Gains are derived per joint from a closed-loop bandwidth ``omega`` (rad/s) and damping ratio
    ``zeta`` with the joint's inertia M_jj at the nominal posture:  Kp = M_jj w^2, Kd = 2 z M_jj w,
    Ki = Kp * omega_i.  Soft gains reproduce the bending/compliance of a large crane (paper, 3.1).
    Order: slew, main boom, outer boom, ext1..ext4.
    """

    omega: tuple[float, ...] = (5.0, 6.0, 6.0, 8.0, 8.0, 8.0, 8.0)
    zeta: tuple[float, ...] = (0.8, 0.8, 0.8, 0.9, 0.9, 0.9, 0.9)
    omega_i: float = 0.5  # integral corner frequency (rad/s): removes steady sag under load slowly
    integral_limit: float = 2.0  # |integrator torque| <= integral_limit * torque limit (anti-windup)
    # Joint velocity limits (rad/s, m/s) of the hydraulic valves; the command u is saturated here.
    velocity_limit: tuple[float, ...] = (0.30, 0.20, 0.25, 0.30, 0.30, 0.30, 0.30)
    # Rotator and latch of the discharge unit: plain PD to their scheduled angle.
    rotator_omega: float = 10.0
    latch_omega: float = 10.0


@dataclasses.dataclass(frozen=True)
class AdmittanceConfig:
    """Cartesian admittance of the nominal controller (paper, eqs. 2-3), per unit virtual mass."""

    kp: float = 3.0  # 1/s^2
    kv: float = 2.5  # 1/s
    ki: float = 0.1  # 1/s^3
    integral_limit: float = 0.2  # |e_i| per axis (m s), anti-windup
    mass: float = 1.0  # M_d (normalised: the gains above are accelerations per metre)
    damping: float = 0.5  # D_d (1/s)
    stiffness: float = 0.0  # K_d on (x_d - x_ref); 0 = x_d only integrates v_d
    v_max: float = 0.60  # saturation of |v_d| (m/s)


@dataclasses.dataclass(frozen=True)
class AntiSwingConfig:
    """Pendulum-aware anti-swing (paper, eqs. 4-9)."""

    enabled: bool = True
    weight: float = 1.0  # w_s
    omega_n: float | None = None  # desired closed-loop natural frequency; None = the pendulum's own
    zeta: float = 0.7
    filter_alpha: float = 0.3  # low-pass coefficient alpha of the swing estimates
    pendulum_length: float | None = None  # None = equivalent length of the unit derived from the model


@dataclasses.dataclass(frozen=True)
class IKConfig:
    """Damped least-squares IK with nullspace posture term (paper, eq. 10)."""

    damping: float = 0.05  # lambda of J^+ = J^T (J J^T + lambda^2 I)^-1
    nullspace_gain: float = 0.3  # k_ns (1/s)
    # Comfortable posture q_c (slew entry unused: the slew has no posture pull).
    posture: tuple[float, ...] = (0.0, 0.55, -0.75, 0.5, 0.5, 0.5, 0.5)
    posture_weight: tuple[float, ...] = (0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    # Reset-time position IK
    iterations: int = 60
    step: float = 0.8


@dataclasses.dataclass(frozen=True)
class ResidualConfig:
    """How the 7-d residual action enters (paper, 3.2.2 and Fig. 2)."""

    enabled: bool = False
    mode: Literal["add", "blend"] = "add"
    # 'add': u = u_nor + scale * a (a in [-1, 1]^7), only in segment B.
    # 'blend': u = (1 - lam) u_nor + lam * scale_blend * a with lam = lam_max * tanh(err / err_ref).
    scale: tuple[float, ...] = (0.02, 0.02, 0.02, 0.03, 0.03, 0.03, 0.03)
    blend_scale: tuple[float, ...] = (0.05, 0.05, 0.05, 0.08, 0.08, 0.08, 0.08)
    blend_lambda_max: float = 0.5
    blend_error_ref: float = 0.05  # m
    segments: tuple[int, ...] = (1,)  # segment ids where the residual acts (0=A, 1=B, 2=C)
    # Action space.  'joint' (the paper): a in [-1, 1]^7 are crane joint velocities, scaled by ``scale``.
    # 'tcp' (ours, not the paper): a in [-1, 1]^3 is a TCP velocity tcp_scale * a (m/s) in the world
    # frame, mapped to joint velocities by the nominal IK's damped pseudo-inverse, u_res = J+_lambda (tcp_scale a).
    # Why: the correction the task needs (experiments/diagnostics/lift_bias_residual.txt: lift the hook
    # ~3 cm/s during the insertion) is then one constant output, instead of a function of the joint
    # configuration J+(q) e_z that the policy must learn across the workspace.  Only with mode 'add'.
    space: Literal["joint", "tcp"] = "joint"
    tcp_scale: tuple[float, float, float] = (0.05, 0.05, 0.05)  # m/s per unit action; nominal B speed is 0.08
    # Decision interval (ours, not the paper; 1 = the paper: a new action every control step).  With k > 1
    # the env takes a new action only on control steps 0, k, 2k, ... of an episode and holds it in between,
    # and PPO decides once per k steps (Brax's action_repeat, set from this).  Why: the correction the task
    # needs is a slow bias; white exploration noise at every 20 ms step averages out in the closed loop
    # (the admittance corrects within ~1 s), and the payoff comes seconds later.  Holding an action k steps
    # makes each exploratory deviation k times longer and shortens the horizon in decisions k-fold.
    hold_steps: int = 1


@dataclasses.dataclass(frozen=True)
class TaskConfig:
    """Episode initialisation and reference trajectory (paper, 3.2.2 C)."""

    side: Side = "both"
    # Container centre workspace on the LEFT side (y > 0); the right side mirrors y.
    container_x: tuple[float, float] = (-2.0, 2.0)
    container_y: tuple[float, float] = (4.5, 7.5)
    # Yaw of the container relative to "insertion direction points away from the truck".
    container_yaw: tuple[float, float] = (-math.radians(20.0), math.radians(20.0))
    # TCP start: uniform in a cube of this edge, centred this high above the B-start TCP point.
    tcp_cube_edge: float = 1.0
    tcp_cube_height: float = 1.8
    # Hook geometry relative to the rings (container frame): tip-centre height above the roof,
    # insertion start/end of the hook crook centre along the container's local x.
    hook_height_above_roof: float = 0.045
    insertion_start_x: float = -0.27
    insertion_end_x: float = 0.0
    lift_height: float = 1.2  # m of TCP rise in segment C
    approach_descent: float = 0.6  # the last metres of A come straight down onto the B start
    # Control points per segment (M = sum) and the proximity switching radius per segment.
    points_per_segment: tuple[int, int, int] = (60, 20, 40)
    switch_radius: tuple[float, float, float] = (0.06, 0.03, 0.05)
    # Reference speed along each segment (feed-forward v_ref, m/s).
    segment_speed: tuple[float, float, float] = (0.50, 0.08, 0.15)
    # Rotator turns the hook beam to the container yaw during A at this rate (rad/s).
    rotator_rate: float = 0.3
    latch_open: float = -1.2
    latch_closed: float = 0.0
    latch_rate: float = 1.0  # rad/s, closing in segment C


@dataclasses.dataclass(frozen=True)
class RewardConfig:
    """Weights c_i of the paper's seven reward terms and their shape parameters, plus one term of ours.

    ``cross_track`` is not in the paper and off by default (weight 0 = the paper's reward).  It was
    added when PPO on the paper's terms lowered the success rate on CPU, on the hypothesis that the
    target terms reward rushing along the path instead of the insertion height; the measurement that
    followed (experiments/diagnostics/reward_of_lift_bias.txt) refuted that: the paper's reward already
    pays a residual that lifts more (+13 % episode return for a hand-written one with 98 % success).
    It stays available (``--set reward.cross_track=2``) for reward-shaping experiments.
    """

    target_coarse: float = 1.0
    target_fine: float = 1.0
    tube: float = 0.5
    progress: float = 1.0
    oscillation: float = 0.3
    lifting: float = 5.0
    smooth: float = 0.05
    sigma: float = 0.1  # m, distance scale of the target terms
    cross_track: float = 0.0  # ours, off: 1 - tanh(e_perp / sigma_cross), e_perp = distance to the active segment
    sigma_cross: float = 0.02  # m, about half the rings' lateral clearance
    lift_height_min: float = 0.5  # z_min of the lifting term (m)


@dataclasses.dataclass(frozen=True)
class TerminationConfig:
    """Paper Table 2 plus time limit and numerical failure."""

    max_reference_distance: float = 0.6  # d_max (m)
    tube_radius: float = 0.2  # r (m)
    max_tube_violations: int = 100  # n (control steps outside the tube)
    max_swing: float = math.radians(25.0)  # theta_max (rad)
    episode_steps: int = 1300  # time limit in control steps
    max_joint_speed: float = 50.0  # |qvel| beyond this is numerical blow-up


@dataclasses.dataclass(frozen=True)
class RandomizationConfig:
    """Domain randomisation, re-sampled at every reset (paper, 3.2.2 C).

    One scale range for all *scaled* quantities (actuator stiffness and damping per joint, passive
    joint damping and friction, nominal-controller gain scale): evaluation groups
    [0.1, 0.49], [0.5, 1.5], [1.51, 2.0].  Container mass and centre of mass have their own ranges.
    """

    enabled: bool = True
    scale_range: tuple[float, float] = (0.5, 1.5)
    container_mass: tuple[float, float] = (100.0, 700.0)  # kg
    com_offset_xy: float = 0.10  # m, uniform in [-a, a] for x and y
    com_height: tuple[float, float] = (0.6, 1.0)  # m above the bottom face


@dataclasses.dataclass(frozen=True)
class EnvConfig:
    """The whole environment: model, rates and every sub-config; dotted names (``task.side``) address its
    fields from the command line (``--set``) and in :func:`replace`."""

    model_path: str = str(DEFAULT_MODEL)
    # physics engine (crane_mjx.sim.physics): 'mjx' (MuJoCo XLA inside the jitted step; GPU and CPU) or
    # 'native' (MuJoCo C on the host through a callback; CPU, several times faster there)
    backend: Backend = "mjx"
    control_dt: float = 0.02  # 50 Hz
    physics_substeps: int = 4  # physics dt = control_dt / substeps (the MJCF timestep is overridden)
    pid: JointPIDConfig = JointPIDConfig()
    admittance: AdmittanceConfig = AdmittanceConfig()
    antiswing: AntiSwingConfig = AntiSwingConfig()
    ik: IKConfig = IKConfig()
    residual: ResidualConfig = ResidualConfig()
    task: TaskConfig = TaskConfig()
    reward: RewardConfig = RewardConfig()
    termination: TerminationConfig = TerminationConfig()
    randomization: RandomizationConfig = RandomizationConfig()

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.physics_substeps

    @property
    def num_control_points(self) -> int:
        return sum(self.task.points_per_segment)


def replace(cfg, **changes):
    """``dataclasses.replace`` that also takes dotted keys: replace(cfg, **{"antiswing.enabled": False})."""
    for key, value in changes.items():
        cfg = _replace_path(cfg, key.split("."), value)
    return cfg


def _replace_path(obj, path: list[str], value):
    if not hasattr(obj, path[0]):
        raise ConfigError(f"unknown config field {'.'.join(path)!r} in {type(obj).__name__}")
    if len(path) == 1:
        return dataclasses.replace(obj, **{path[0]: tuple(value) if isinstance(value, list) else value})
    return dataclasses.replace(obj, **{path[0]: _replace_path(getattr(obj, path[0]), path[1:], value)})


def _require(cond: bool, message: str) -> None:
    if not cond:
        raise ConfigError(message)


def _range(name: str, lo_hi: tuple[float, float], lower: float | None = None) -> None:
    lo, hi = lo_hi
    _require(lo <= hi, f"{name}: lower bound {lo} is above upper bound {hi}")
    if lower is not None:
        _require(lo >= lower, f"{name}: must be >= {lower}, got {lo}")


def validate(cfg: EnvConfig) -> EnvConfig:
    """Check every value that would otherwise fail deep inside JAX; returns cfg for chaining."""
    _require(pathlib.Path(cfg.model_path).is_file(), f"model file not found: {cfg.model_path}")
    _require(cfg.backend in BACKENDS, f"backend must be one of {', '.join(BACKENDS)}, got {cfg.backend!r}")
    _require(cfg.control_dt > 0, f"control_dt must be > 0, got {cfg.control_dt}")
    _require(cfg.physics_substeps >= 1, f"physics_substeps must be >= 1, got {cfg.physics_substeps}")
    _require(cfg.physics_dt <= 0.01, f"physics dt {cfg.physics_dt:.4f} s is too coarse for stable contacts (<= 0.01)")
    p = cfg.pid
    for name in ("omega", "zeta", "velocity_limit"):
        vals = getattr(p, name)
        _require(len(vals) == 7, f"pid.{name} needs 7 values (one per crane joint), got {len(vals)}")
        _require(all(v > 0 for v in vals), f"pid.{name} must be positive, got {vals}")
    _require(p.omega_i >= 0, f"pid.omega_i must be >= 0, got {p.omega_i}")
    a = cfg.admittance
    for name in ("kp", "kv", "ki", "mass", "damping", "stiffness", "v_max", "integral_limit"):
        _require(getattr(a, name) >= 0, f"admittance.{name} must be >= 0, got {getattr(a, name)}")
    _require(a.mass > 0 and a.v_max > 0, "admittance.mass and admittance.v_max must be > 0")
    s = cfg.antiswing
    _require(s.zeta >= 0 and s.weight >= 0, "antiswing.zeta and antiswing.weight must be >= 0")
    _require(0 < s.filter_alpha <= 1, f"antiswing.filter_alpha must be in (0, 1], got {s.filter_alpha}")
    _require(s.omega_n is None or s.omega_n > 0, f"antiswing.omega_n must be > 0, got {s.omega_n}")
    _require(s.pendulum_length is None or s.pendulum_length > 0, "antiswing.pendulum_length must be > 0")
    _require(cfg.ik.damping > 0 and cfg.ik.nullspace_gain >= 0, "ik.damping must be > 0, ik.nullspace_gain >= 0")
    _require(len(cfg.ik.posture) == 7 and len(cfg.ik.posture_weight) == 7, "ik.posture(_weight) need 7 values")
    r = cfg.residual
    _require(r.mode in ("add", "blend"), f"residual.mode must be 'add' or 'blend', got {r.mode!r}")
    _require(len(r.scale) == 7 and all(v >= 0 for v in r.scale), "residual.scale needs 7 values >= 0")
    _require(all(sg in (0, 1, 2) for sg in r.segments), f"residual.segments must be in (0, 1, 2): {r.segments}")
    _require(r.space in ("joint", "tcp"), f"residual.space must be 'joint' or 'tcp', got {r.space!r}")
    _require(len(r.tcp_scale) == 3 and all(v >= 0 for v in r.tcp_scale), "residual.tcp_scale needs 3 values >= 0")
    _require(r.space == "joint" or r.mode == "add", "residual.space 'tcp' needs residual.mode 'add'")
    _require(isinstance(r.hold_steps, int) and r.hold_steps >= 1, f"residual.hold_steps must be an integer >= 1, got {r.hold_steps!r}")
    t = cfg.task
    _require(t.side in ("left", "right", "both"), f"task.side must be left, right or both, got {t.side!r}")
    _range("task.container_x", t.container_x)
    _range("task.container_y", t.container_y, lower=2.5)
    _range("task.container_yaw", t.container_yaw)
    _require(all(n >= 2 for n in t.points_per_segment), "task.points_per_segment must be >= 2 each")
    _require(all(v > 0 for v in t.switch_radius + t.segment_speed), "task.switch_radius/segment_speed > 0")
    _require(t.tcp_cube_edge >= 0 and t.lift_height > 0, "task.tcp_cube_edge >= 0 and task.lift_height > 0")
    w = cfg.termination
    _require(w.tube_radius > 0 and w.max_reference_distance > 0 and w.max_swing > 0,
             "termination radii and max_swing must be > 0")
    _require(w.episode_steps >= 1 and w.max_tube_violations >= 1, "termination step counts must be >= 1")
    d = cfg.randomization
    _range("randomization.scale_range", d.scale_range, lower=0.0)
    _require(d.scale_range[0] > 0, f"randomization.scale_range must be > 0 (a zero gain is no crane), got {d.scale_range}")
    _range("randomization.container_mass", d.container_mass, lower=1.0)
    _range("randomization.com_height", d.com_height, lower=0.0)
    _require(d.com_offset_xy >= 0, "randomization.com_offset_xy must be >= 0")
    _require(cfg.reward.sigma > 0, "reward.sigma must be > 0")
    _require(cfg.reward.sigma_cross > 0, "reward.sigma_cross must be > 0")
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
