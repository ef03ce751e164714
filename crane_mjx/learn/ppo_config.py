"""Typed PPO configuration and presets; ``ppo_kwargs`` maps it onto ``brax.training.agents.ppo.train``.

Presets (docs/training.md, "Presets", has what each was measured to do):
  quick  - the default: the cpu_tcp_1s recipe under native physics, 5.12M steps (about 10 min on 2 CPU cores).
  smoke  - seconds to minutes on 2 CPU cores: 32 envs, short episodes; the tests' runs start from it.
  paper  - the paper's formulation at its scale (full 1300-step episodes, policy MLP [128, 64, 32], 81,920
           samples per update, 50M steps) with the PPO settings under which it learns here (``paper``'s
           docstring says which; none is the paper's).
  paper_two_phase - paper with the learning rate at 1e-3 to 8,192,000 env steps, then paper's 3e-4.
  paper_plain - the same formulation under Brax's PPO with no change of ours (2,048 envs x 20 steps).
  cpu    - the paper's task and network at a batch two CPU cores carry (128 envs).
  cpu_tcp_1s - cpu with a TCP-velocity residual decided every second, the policy gated to segment B,
           discount 0.99 per decision, reward_scaling 0.01 (0.003 for tracking_rrl), learning rate 1e-3.
  cpu_tcp_1s_hydraulic, cpu_tcp_1s_perception - cpu_tcp_1s with the hydraulic actuators or the perception
           model on.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

from crane_mjx import fields
from crane_mjx.errors import ConfigError
from crane_mjx.fields import replace, spec
from crane_mjx.learn import networks
from crane_mjx.sim.config import PRESETS, EnvConfig


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Policy and value networks (``crane_mjx.learn.networks`` builds them).  A field with a ``help`` is a flag of
    ``crane_mjx.train`` (its name with dashes); ``zero_init_mean`` is not, a residual that starts at zero being
    the method.  The options marked *ours* are not the paper's; docs/training.md ("Options of ours") says what
    each does and why, and "What made PPO learn here" what it changed."""

    policy_hidden: tuple[int, ...] = spec((128, 64, 32), ge=1, help="policy MLP layer widths")  # paper, 3.2.2
    value_hidden: tuple[int, ...] = spec((256, 256, 128), ge=1, help="value MLP layer widths")
    init_noise_std: float = spec(0.3, gt=0, help="initial std of the residual's Gaussian exploration (action units)")
    zero_init_mean: bool = True  # mean layer starts at zero: u = u_nor at the first step
    # Asymmetric actor-critic: the value network also sees the container state (env.PRIVILEGED_FEATURES), the
    # policy keeps the paper's 78 observations.  Whether the hooks caught the rings is otherwise visible to the
    # critic only seconds after the insertion, too late for GAE to credit the insertion with the lift.
    privileged_critic: bool = spec(
        False, help="value network also sees the container state (asymmetric actor-critic; ours)"
    )
    # The value network also sees the episode's randomised parameters (env.EPISODE_PARAM_FEATURES: container mass
    # and COM, the actuator and cardan-joint scales, the nominal gains' scale).  They decide how far the TCP sags
    # and how soon the hooks meet the rings, which the policy's observation shows only through their effects; over
    # a wide randomisation range (a soft crane beside a stiff one) a critic without them averages returns that
    # differ by the crane.  The policy keeps the paper's 78 observations.
    critic_episode_params: bool = spec(
        False, help="value network also sees the episode's randomised parameters (23 values; ours)"
    )
    # The critic without the observation's previous-action slot (observations.LAYOUT['prev_action'], the
    # sampled residual of the step before): through it the value of a state holds the exploration noise of the
    # action that led there, so the bootstrap in the advantage can read the noise instead of its effect.
    critic_without_previous_action: bool = spec(
        False, help="value network does not see the previous residual action (the observation's last 7; ours)"
    )
    # Where the env ignores the residual (segments A and C, 2/3 of an episode) the policy's mean is 0 and its std
    # a constant without gradient: those steps' sampled actions have no effect, so their advantage-weighted
    # log-probabilities would only add noise to the policy gradient.  The env computes the gate
    # (wrappers: obs['residual_active']).
    gate_policy: bool = spec(False, help="policy mean 0 and no policy gradient where the residual does not act (ours)")
    # Normalised observations clipped to [-c, c] before both networks, as skrl's RunningStandardScaler (the
    # paper's trainer) clips at 5; Brax does not clip.  A feature that hardly varies in the first batches (the
    # privileged critic's container height before the first lifts) gets a tiny running std, and once it varies
    # its normalised value is huge.  None = no clip (Brax's).
    observation_clip: float | None = spec(
        None, gt=0, help="normalised observations clipped to [-c, c] for both networks (skrl: 5; default none)"
    )
    # Policy mean equivariant under the task's left/right mirror (crane_mjx.sim.symmetry): mean(o) = (f(o) +
    # M_a f(M_o o)) / 2, so the mirrored situation gets exactly the mirrored residual and every sample trains
    # both sides.  The simulated task is mirror-symmetric, a trained MLP is not.  The std stays the network's.
    mirror_symmetric_policy: bool = spec(
        False, help="policy mean made equivariant under the left/right mirror (both sides act alike; ours)"
    )
    # The hidden layers' nonlinearity in both networks.  The paper does not name one; Brax's default is swish.
    # Why a choice: on a CPU swish costs much of the PPO update, tanh far less (scripts/update_step_cost.py
    # --activations; docs/performance.md).  skrl_ppo keeps skrl's own (elu).  swish_tanh is swish computed
    # through tanh's kernel (networks.swish_via_tanh): the same function, and no cheaper.
    activation: Literal["swish", "swish_tanh", "relu", "tanh", "elu"] = spec(
        "swish", help="hidden-layer nonlinearity of both networks (Brax's default swish; the paper names none)"
    )

    @property
    def dict_observation(self) -> bool:
        """Whether the networks read Brax's dict observation instead of the plain 78 values."""
        return self.critic_input or self.gate_policy

    @property
    def critic_input(self) -> bool:
        """Whether the value network reads its own observation ('privileged_state') beside the policy's."""
        return self.privileged_critic or self.critic_episode_params or self.critic_without_previous_action


@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """Brax PPO's settings (``brax.training.agents.ppo.train``'s keyword of the same name unless the help says
    otherwise); every field is a flag of ``crane_mjx.train``."""

    num_timesteps: int = spec(
        50_000_000, ge=1, help="env steps to train for (control steps, or decisions with residual.hold_steps > 1)"
    )
    num_envs: int = spec(2048, ge=1, help="parallel training envs")
    num_eval_envs: int = spec(256, ge=1, help="episodes per evaluation")
    num_evals: int = spec(
        26,
        ge=2,
        why="an initial and a final evaluation",
        help="evaluations (and checkpoints) over the run, the first at step 0",
    )
    learning_rate: float = spec(3e-4, gt=0, help="Adam learning rate")
    entropy_cost: float = spec(1e-3, ge=0, help="weight of the entropy bonus")
    # 0.999: a horizon of ~1000 control steps = 20 s, because the lift that rewards an insertion follows it
    # by seconds (docs/research_log.md has the runs with shorter horizons)
    discounting: float = spec(
        0.999, gt=0, le=1, help="discount gamma per env step (per decision with residual.hold_steps > 1)"
    )
    gae_lambda: float = spec(0.95, ge=0, le=1, help="GAE lambda")
    unroll_length: int = spec(20, ge=1, help="env steps per env between PPO updates")
    batch_size: int = spec(256, ge=1, help="envs per minibatch")
    num_minibatches: int = spec(16, ge=1, help="minibatches per update")
    num_updates_per_batch: int = spec(4, ge=1, help="passes over the collected data per update")
    clipping_epsilon: float = spec(0.2, gt=0, help="PPO ratio clipping")
    reward_scaling: float = spec(
        0.1, gt=0, help="factor on the reward before the losses (sets the value targets' scale)"
    )
    max_grad_norm: float = spec(1.0, gt=0, help="clip of the joint policy+value gradient norm")
    vf_loss_coefficient: float = spec(0.5, gt=0, help="weight of the value loss")
    clipping_epsilon_value: float | None = spec(
        None, gt=0, help="value-loss clipping around the rollout's values, in scaled reward units (default none)"
    )
    # ADAPTIVE_KL: Brax's (rsl_rl's and skrl's) rule, the learning rate / 1.5 when an update's KL > 2 x
    # desired_kl and x 1.5 when it is < desired_kl / 2, within [1e-5, 1e-2]; learning_rate is its start
    learning_rate_schedule: Literal["NONE", "ADAPTIVE_KL"] = spec(
        "NONE", help="NONE (a constant learning rate) or ADAPTIVE_KL (it follows desired_kl)"
    )
    desired_kl: float = spec(0.01, gt=0, help="KL per update that learning_rate_schedule ADAPTIVE_KL aims at")
    # One drop of the learning rate: learning_rate for the first learning_rate_switch_step env steps, then
    # learning_rate_after_switch.  The run goes on in the same process as a --resume from its checkpoint at the
    # switch would: networks and normaliser carried, Adam's moments fresh, the training epoch compiled again
    # (Brax makes the rate a constant of its update).  Why: at the paper preset's 3e-4 tracking + RRL stays
    # near its nominal controller for millions of steps, and a higher rate throughout leaves sooner but climbs
    # more slowly after (docs/training.md, "One learning-rate drop", has the runs).  0 = no switch.
    learning_rate_switch_step: int = spec(
        0, ge=0, help="env step at which the learning rate becomes learning_rate_after_switch (0: never; ours)"
    )
    learning_rate_after_switch: float | None = spec(
        None, gt=0, help="Adam learning rate from learning_rate_switch_step on (ours)"
    )
    # Critic burn-in (Silver et al. 2018, "Residual Policy Learning": a residual that starts at zero, the critic
    # trained alone first): for the first critic_burn_in_steps env steps the gated policy reads its gate as
    # off everywhere, so its mean stays 0 and it gets no gradient while the value network fits the returns of the
    # controller that acts (the nominal one plus the initial exploration noise); then the policy learns against
    # a critic that is no longer random.  Needs network.gate_policy (the gate is the switch).
    critic_burn_in_steps: int = spec(
        0, ge=0, help="env steps at the start in which only the value network learns (needs gate_policy; ours)"
    )
    normalize_observations: bool = spec(True, help="running observation normalisation")
    seed: int = spec(0, ge=0, help="training seed")
    # Every evaluation runs the same num_eval_envs episodes (seed eval_seed, the same for every run), so
    # evaluations are paired with each other and with step 0 (= the nominal controller); False = Brax's
    # default, fresh episodes at each evaluation.
    fixed_eval_episodes: bool = spec(
        True, help="every evaluation runs the same episodes (ours; false = brax's fresh episodes)"
    )
    eval_seed: int = spec(20_261_214, ge=0, help="seed of the fixed evaluation episodes")
    # The evaluation's physics engine, None = the training env's.  Why another: the study judges policies
    # under native physics, so an MJX run's checkpoints are then ranked by the engine they will be judged on
    # (sim-to-sim).  It does not make a GPU run faster: an evaluation is 1,300 sequential steps either way,
    # and on an H100 host's 16 cores MuJoCo C took 15.7 s where MJX on the card took 10.3 s
    # (docs/performance.md).
    eval_backend: Literal["mjx", "native"] | None = spec(
        None, help="physics engine of the evaluations (default: the training env's; native: MuJoCo C on the host)"
    )
    # Episode statistics of the *training* envs (stochastic policy), logged as train_episode/* every
    # training_metrics_steps env steps: one host callback per PPO update, negligible next to an update.
    log_training_metrics: bool = spec(
        True, help="log the training envs' own episodes (train_episode/*; a host callback per update)"
    )
    training_metrics_steps: int = spec(1_000_000, ge=1, help="env steps between two train_episode/* logs")
    # Brax shards the envs over the devices and averages the gradients
    max_devices_per_host: int | None = spec(
        None, ge=1, help="local devices to train on, the envs split evenly over them (default: all)"
    )
    network: NetworkConfig = NetworkConfig()


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    variant: str = "tracking_antiswing_rrl"  # one of config.PRESETS with a residual
    env: EnvConfig = dataclasses.field(default_factory=lambda: PRESETS["tracking_antiswing_rrl"]())
    ppo: PPOConfig = PPOConfig()


def smoke(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    env = replace(
        PRESETS[variant](),
        **{
            "task.tcp_cube_height": 0.6,
            "task.tcp_cube_edge": 0.4,
            "task.points_per_segment": (20, 20, 20),
            "task.lift_height": 0.8,
            "termination.episode_steps": 450,
        },
    )
    ppo = PPOConfig(
        num_timesteps=300_000,
        num_envs=32,
        num_eval_envs=32,
        num_evals=4,
        unroll_length=10,
        batch_size=32,
        num_minibatches=4,
        num_updates_per_batch=4,
        learning_rate=1e-3,
        training_metrics_steps=50_000,
    )
    return TrainConfig(variant=variant, env=env, ppo=ppo)


def paper(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    """The paper's formulation (joint-space residual at every control step, its observation, reward and policy
    network, the paper's task) with the PPO settings under which it learns here.  Where they differ from
    ``paper_plain`` (none of them is the paper's; docs/training.md, "What made PPO learn here"):

    * the value network sees the container (``privileged_critic``) and not the previous-action slot
      (``critic_without_previous_action``); the policy keeps the paper's 78 observations;
    * the policy is gated to segment B, where the residual acts (``gate_policy``);
    * normalised observations clipped at 5, as skrl's scaler does (``observation_clip``);
    * a longer credit window at the same 81,920 samples per update: 1,024 envs x 80 steps (batch 64 x 16
      minibatches) instead of 2,048 x 20, and GAE lambda 0.99 instead of 0.95.

    What each changed, with the runs, is in docs/training.md ("What made PPO learn here")."""
    base = paper_plain(variant)
    network = dataclasses.replace(
        base.ppo.network,
        privileged_critic=True,
        critic_without_previous_action=True,
        gate_policy=True,
        observation_clip=5.0,
    )
    ppo = dataclasses.replace(
        base.ppo, num_envs=1024, unroll_length=80, batch_size=64, gae_lambda=0.99, network=network
    )
    return dataclasses.replace(base, ppo=ppo)


def paper_two_phase(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    """``paper`` with the learning rate at 1e-3 for the first 8,192,000 env steps (four evaluation intervals),
    then the preset's 3e-4 (``learning_rate_switch_step``): fewer steps to 95 % for tracking + RRL, about the
    same for the full system (docs/training.md, "Presets", has what it was measured to do)."""
    base = paper(variant)
    ppo = dataclasses.replace(
        base.ppo, learning_rate=1e-3, learning_rate_switch_step=8_192_000, learning_rate_after_switch=3e-4
    )
    return dataclasses.replace(base, ppo=ppo)


def paper_plain(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    """The paper's formulation under Brax's PPO at the paper's scale with no change of ours: 2,048 envs x 20
    steps per update, GAE lambda 0.95, the critic reading the policy's observation.  It does not learn here
    (experiments/training_cpu/native_paper_joint_full: 77.3 % -> 30.9 % in 50.5M steps); the reference
    against which experiments/learning's runs name their changes."""
    return TrainConfig(variant=variant, env=PRESETS[variant](), ppo=PPOConfig())


def cpu(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    # 128 envs x 20 steps x 8 minibatches = 20480 env steps per update; an evaluation (64 envs, one full
    # episode) costs about a minute on 2 cores, so one every ~500k steps.
    ppo = PPOConfig(
        num_timesteps=20_000_000,
        num_envs=128,
        num_eval_envs=64,
        num_evals=41,
        unroll_length=20,
        batch_size=128,
        num_minibatches=8,
        num_updates_per_batch=4,
        training_metrics_steps=200_000,
    )
    return TrainConfig(variant=variant, env=PRESETS[variant](), ppo=ppo)


def cpu_tcp_1s(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    base = cpu(variant)
    env = replace(base.env, **{"residual.space": "tcp", "residual.hold_steps": 50})
    # 128 envs x 5 decisions x 50 control steps x (64 x 2 / 128) = 32k control steps per update; an
    # evaluation every 500k steps (~8 min on 2 cores)
    no_antiswing = variant == "tracking_rrl"
    ppo = dataclasses.replace(
        base.ppo,
        num_timesteps=8_000_000 if no_antiswing else 6_000_000,
        num_evals=17 if no_antiswing else 13,
        unroll_length=5,
        batch_size=64,
        num_minibatches=2,
        discounting=0.99,
        reward_scaling=0.003 if no_antiswing else 0.01,
        learning_rate=1e-3,
        network=dataclasses.replace(base.ppo.network, gate_policy=True),
    )
    return TrainConfig(variant=variant, env=env, ppo=ppo)


def quick(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    """The first run on a CPU: ``cpu_tcp_1s`` under MuJoCo C physics (the same episodes as MJX, several times
    faster on a CPU) for 5.12M steps with an evaluation every 512k, about 10 min on 2 CPU cores for the full
    system."""
    base = cpu_tcp_1s(variant)
    ppo = dataclasses.replace(base.ppo, num_timesteps=5_120_000, num_evals=11)
    return TrainConfig(variant=variant, env=replace(base.env, backend="native"), ppo=ppo)


def cpu_tcp_1s_hydraulic(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    """``cpu_tcp_1s`` with the hydraulic actuators on (experiments/training_cpu/native_cpu_tcp_1s_hydraulic)."""
    base = cpu_tcp_1s(variant)
    return dataclasses.replace(base, env=replace(base.env, **{"actuator.model": "hydraulic"}))


def cpu_tcp_1s_perception(variant: str = "tracking_antiswing_rrl") -> TrainConfig:
    """``cpu_tcp_1s`` with the perception model on at its documented level
    (experiments/training_cpu/native_cpu_tcp_1s_perception)."""
    base = cpu_tcp_1s(variant)
    return dataclasses.replace(base, env=replace(base.env, **{"perception.enabled": True}))


TRAIN_PRESETS = {
    "quick": quick,
    "smoke": smoke,
    "paper": paper,
    "paper_two_phase": paper_two_phase,
    "paper_plain": paper_plain,
    "cpu": cpu,
    "cpu_tcp_1s": cpu_tcp_1s,
    "cpu_tcp_1s_hydraulic": cpu_tcp_1s_hydraulic,
    "cpu_tcp_1s_perception": cpu_tcp_1s_perception,
}
RRL_VARIANTS = ("tracking_rrl", "tracking_antiswing_rrl")


def eval_interval(p: PPOConfig) -> float:
    """Env steps between two evaluations as the run was configured (Brax rounds up to whole updates)."""
    return p.num_timesteps / (p.num_evals - 1)


def epoch_env_steps(p: PPOConfig, hold_steps: int) -> int:
    """Env (control) steps of one Brax epoch, from one evaluation to the next, of a run configured as ``p``
    with ``hold_steps`` control steps per decision: Brax rounds num_timesteps / (num_evals - 1) up to whole
    training steps, so a run trains (num_evals - 1) x this, at least num_timesteps."""
    training_step = p.batch_size * p.unroll_length * p.num_minibatches * hold_steps
    return math.ceil(p.num_timesteps / (max(p.num_evals - 1, 1) * training_step)) * training_step


def eval_env_config(cfg: TrainConfig) -> EnvConfig:
    """The env config of the evaluation episodes: the training env's, on ``ppo.eval_backend`` where set."""
    backend = cfg.ppo.eval_backend
    return cfg.env if backend is None or backend == cfg.env.backend else replace(cfg.env, backend=backend)


def extend_run(cfg: TrainConfig, num_timesteps: int) -> TrainConfig:
    """The run's config with a new total step count (``--resume --num-timesteps``) and the same epoch, so the
    extended run evaluates at the steps it did before and ends at the first whole epoch at or after
    ``num_timesteps``.  Brax derives the epoch from num_timesteps and num_evals; where no num_evals gives the
    run's epoch for ``num_timesteps`` (the paper preset's 2,048,000 for 41M: 1,966,080 or 2,129,920), the
    total is rounded up to that whole epoch, as Brax would train to it anyway."""
    p, hold_steps = cfg.ppo, cfg.env.residual.hold_steps
    epoch = epoch_env_steps(p, hold_steps)
    epochs = -(-num_timesteps // epoch)  # Brax trains whole epochs, at least num_timesteps
    extended = dataclasses.replace(p, num_timesteps=num_timesteps, num_evals=epochs + 1)
    if epoch_env_steps(extended, hold_steps) != epoch:
        extended = dataclasses.replace(extended, num_timesteps=epochs * epoch)
    return dataclasses.replace(cfg, ppo=extended)


def validate_train(cfg: TrainConfig, device_count: int = 1) -> TrainConfig:
    from crane_mjx.sim.config import validate

    if cfg.variant not in RRL_VARIANTS:
        raise ConfigError(
            f"variant must be one of {RRL_VARIANTS} (a configuration with a residual), got {cfg.variant!r}"
        )
    validate(cfg.env)
    fields.check(cfg.ppo, "ppo.")  # every PPO value's type and range, from the field definitions above
    p = cfg.ppo
    if not cfg.env.residual.enabled:
        raise ConfigError("training needs residual.enabled = True", key="residual.enabled")
    if p.num_envs % device_count:
        raise ConfigError(
            f"ppo.num_envs ({p.num_envs}) must be divisible by the device count ({device_count}): "
            "each device steps the same number of envs",
            key="ppo.num_envs",
        )
    if p.batch_size % device_count:
        raise ConfigError(
            f"ppo.batch_size ({p.batch_size}) must be divisible by the device count ({device_count}): "
            "each device takes its share of every minibatch",
            key="ppo.batch_size",
        )

    if (p.batch_size * p.num_minibatches) % p.num_envs:
        raise ConfigError(
            f"ppo.batch_size * ppo.num_minibatches ({p.batch_size * p.num_minibatches}) must be "
            f"divisible by ppo.num_envs ({p.num_envs})",
            key="ppo.batch_size",
        )
    switch = p.learning_rate_switch_step
    if (switch == 0) != (p.learning_rate_after_switch is None):
        raise ConfigError(
            "ppo.learning_rate_switch_step and ppo.learning_rate_after_switch go together: give both (or neither)",
            key="ppo.learning_rate_switch_step" if switch == 0 else "ppo.learning_rate_after_switch",
        )
    if switch:
        epoch = epoch_env_steps(p, cfg.env.residual.hold_steps)
        if p.learning_rate_schedule != "NONE":
            raise ConfigError(
                f"ppo.learning_rate_switch_step needs learning_rate_schedule NONE (got {p.learning_rate_schedule}: "
                "that schedule sets the rate itself)",
                key="ppo.learning_rate_switch_step",
            )
        if switch % epoch or switch >= p.num_timesteps:
            raise ConfigError(
                f"ppo.learning_rate_switch_step ({switch:,d}) must be a whole number of evaluation intervals "
                f"({epoch:,d} env steps each) below ppo.num_timesteps ({p.num_timesteps:,d}): the switch "
                "continues the run from its checkpoint there",
                key="ppo.learning_rate_switch_step",
            )
    if p.critic_burn_in_steps and not p.network.gate_policy:
        raise ConfigError(
            "ppo.critic_burn_in_steps needs ppo.network.gate_policy = true: the policy's gate is what holds it "
            "at its initial mean during the burn-in",
            key="ppo.critic_burn_in_steps",
        )
    hold = cfg.env.residual.hold_steps
    if cfg.env.termination.episode_steps % hold:
        raise ConfigError(
            f"termination.episode_steps ({cfg.env.termination.episode_steps}) must be divisible by "
            f"residual.hold_steps ({hold}): Brax evaluates episode_steps // hold_steps decisions",
            key="residual.hold_steps",
        )
    return cfg


def ppo_kwargs(cfg: TrainConfig) -> dict:
    """Keyword arguments of brax.training.agents.ppo.train (environment and callbacks excluded)."""
    p = cfg.ppo
    return dict(
        num_timesteps=p.num_timesteps,
        num_envs=p.num_envs,
        num_eval_envs=p.num_eval_envs,
        num_evals=p.num_evals,
        episode_length=cfg.env.termination.episode_steps,
        learning_rate=p.learning_rate,
        entropy_cost=p.entropy_cost,
        discounting=p.discounting,
        gae_lambda=p.gae_lambda,
        unroll_length=p.unroll_length,
        batch_size=p.batch_size,
        num_minibatches=p.num_minibatches,
        num_updates_per_batch=p.num_updates_per_batch,
        clipping_epsilon=p.clipping_epsilon,
        reward_scaling=p.reward_scaling,
        max_grad_norm=p.max_grad_norm,
        vf_loss_coefficient=p.vf_loss_coefficient,
        clipping_epsilon_value=p.clipping_epsilon_value,
        learning_rate_schedule=p.learning_rate_schedule,
        desired_kl=p.desired_kl,
        normalize_observations=p.normalize_observations,
        seed=p.seed,
        deterministic_eval=True,
        log_training_metrics=p.log_training_metrics,
        # Brax's EpisodeMetricsLogger counts decisions (wrapper steps), not control steps
        training_metrics_steps=max(1, p.training_metrics_steps // cfg.env.residual.hold_steps),
        network_factory=networks.network_factory(p.network),
        action_repeat=cfg.env.residual.hold_steps,
        max_devices_per_host=p.max_devices_per_host,
    )
