"""Typed PPO configuration and presets; ``ppo_kwargs`` maps it onto ``brax.training.agents.ppo.train``.

Presets:
  quick  - the default: the cpu_tcp_1s recipe below under native physics, 5.12M steps (about 10 min on 2
           CPU cores); its evaluation success rises above the nominal controller's.
  smoke  - minutes on 2 CPU cores: 32 envs, short episodes (TCP starts 0.6 m over the B start, 450-step
           limit), enough updates that the eval return and the residual penalty move measurably.
  paper  - the paper's formulation at its scale (full 1300-step episodes, policy MLP [128, 64, 32], 81,920
           samples per update, 50M steps) with the PPO settings under which it learns here (``paper``'s
           docstring says which and why; none is the paper's).
  paper_plain - the same formulation under Brax's PPO with no change of ours (2,048 envs x 20 steps, the
           critic on the policy's observation): the setting that did not learn here.
  cpu    - the paper's task and network unchanged (full 1300-step episodes, same evaluation conditions) at
           a batch two CPU cores can carry (128 envs, ~15 s per PPO update): the fallback when no GPU is
           available, run for hours with --time-budget-min and --resume.
  cpu_tcp_1s - the cpu preset with the changes under which PPO raises success on 2 CPU cores (none of
           them the paper's; docs/training.md): the residual is a TCP velocity (residual.space 'tcp'), a new
           decision every 50 control steps = 1 s (residual.hold_steps), the policy gated to segment B,
           discount 0.99 per decision, reward_scaling 0.01 (value targets of tens, not hundreds), learning
           rate 1e-3, 32k control steps per update.  tracking_rrl (no anti-swing controller: larger swing
           penalties per step, larger returns) takes reward_scaling 0.003 and 8M steps, the scale at which
           its value loss comes down (docs/research_log.md has the runs at other scales).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Literal

from crane_mjx import fields
from crane_mjx.errors import ConfigError
from crane_mjx.fields import replace, spec
from crane_mjx.sim.config import PRESETS, EnvConfig


@dataclasses.dataclass(frozen=True)
class NetworkConfig:
    """Policy and value networks.  A field with a ``help`` is a flag of ``crane_mjx.train`` (its name with
    dashes); ``zero_init_mean`` is not, a residual that starts at zero being the method."""

    policy_hidden: tuple[int, ...] = spec((128, 64, 32), ge=1, help="policy MLP layer widths")  # paper, 3.2.2
    value_hidden: tuple[int, ...] = spec((256, 256, 128), ge=1, help="value MLP layer widths")
    init_noise_std: float = spec(0.3, gt=0, help="initial std of the residual's Gaussian exploration (action units)")
    zero_init_mean: bool = True  # mean layer starts at zero: u = u_nor at the first step
    # Brax's mean_clip_scale: the mean is c * x / (1 + |x|), inside (-c, c).  Why: the env clips the sampled
    # action to [-1, 1], so a mean outside the box gets no gradient back from the clipped action (the paper
    # run's mean reached -1.53); 1.0 keeps the mean inside the box.  None = an unbounded mean (the paper's).
    mean_clip_scale: float | None = spec(
        None, gt=0, help="policy mean squashed into (-c, c), c = this value (brax's mean_clip_scale; default none)"
    )
    # Asymmetric actor-critic (ours, not the paper): the value network also sees the container state
    # (env.PRIVILEGED_FEATURES); the policy keeps the paper's 78 observations, so a trained policy runs
    # without them.  Why: with only the policy's observation, whether the hooks caught the rings becomes
    # visible to the critic seconds after the insertion, too late for GAE (lambda 0.95: ~20 steps) to
    # credit the insertion actions with the lift.
    privileged_critic: bool = spec(
        False, help="value network also sees the container state (asymmetric actor-critic; ours)"
    )
    # The critic also sees the episode's randomised parameters (ours; env.EPISODE_PARAM_FEATURES: container
    # mass and centre of mass, actuator gain scales, cardan damping and friction, admittance gain scale), as
    # asymmetric actor-critics for domain randomisation do.  Why: they set how far the TCP sags under the load
    # and how hard the container is to lift, which a critic otherwise sees only through their effects (the
    # critic's bootstrap is what points the training's estimate down along the lift:
    # scripts/diagnostics/gradient_along_lift.py).  On e8's setting it did not remove the walk down
    # (experiments/learning/e11_paper_privileged_clip5_params).
    critic_episode_params: bool = spec(
        False, help="value network also sees the episode's randomised parameters (asymmetric actor-critic; ours)"
    )
    # The critic without the observation's previous-action slot (ours; observations.LAYOUT['prev_action'], the
    # sampled, clipped residual of the step before).  Why: through that slot the state a critic values after an
    # action holds the action's exploration noise itself (for k decisions with noise_hold_steps k), so the
    # bootstrap in the advantage can read the noise directly instead of its effect on the crane.  On e8's setting
    # it made the walk down shallower without removing it (experiments/learning/e12*); with gate_policy as well
    # the residual lifted in all three seeds run to 10.24M (e13*); run on to 20.48M, seeds 0 and 1 collapsed and
    # seed 2 held, and seed 1 with a longer credit window after 10.24M (e17s1: 1,024 envs x 80 steps, lambda 0.99)
    # rose to 100 % of the evaluation episodes.
    critic_without_previous_action: bool = spec(
        False, help="value network does not see the previous residual action (the observation's last 7; ours)"
    )
    # Policy gated to the residual's segments (ours, not the paper): where the env ignores the residual
    # (segments A and C by default, 2/3 of an episode) the policy's mean is 0 and its std a constant without
    # gradient, so those steps add nothing to the policy gradient.  Why: their sampled actions have no
    # effect, so their advantage-weighted log-probabilities are pure noise in the update, and the shared
    # network carries that noise into segment B.  The env computes the gate (wrappers: obs['residual_active']).
    gate_policy: bool = spec(False, help="policy mean 0 and no policy gradient where the residual does not act (ours)")
    # Value normalisation (ours, after skrl's value preprocessor; learn/losses.py): the value network's output
    # v is standardised, V = mu + sigma * v, and its loss is taken on (target - V) / sigma, so its targets
    # are O(1) whatever the reward's scale.  mu and sigma are the running mean and std of the discounted
    # return accumulated since the episode's start (the running return of SB3's VecNormalize: over the steps
    # of whole episodes it has the spread of the return-to-go, not its exact statistics), which the training
    # wrapper writes into the observation ('discounted_return') so that Brax's observation normaliser keeps
    # them (summed over the devices) with no state of our own.
    normalize_values: bool = spec(
        False, help="value network learns standardised returns (running mean/std of the discounted return; ours)"
    )

    # Exploration noise held (ours, after gSDE's noise resampled every n steps): the policy still decides at every
    # step (mean and std from the current observation), but its Gaussian noise eps, x = mean + std * eps, is
    # drawn once per this many decisions (and at each episode start) and kept in between; the log-probability is
    # the per-step Gaussian's.  Why: white joint-velocity noise at 50 Hz is averaged away by the closed loop
    # (PID, admittance, IK), so one step's noise hardly moves the hooks, and neither the critic nor the
    # advantages see what a higher hook is worth (scripts/diagnostics/gradient_along_lift.py: the training's
    # estimate along the lift has the wrong sign); held k steps, a deviation moves them as a held residual
    # does, while the decisions stay per step (the paper's formulation).  The training wrapper draws eps and
    # hands it to the policy in obs['exploration_noise'].  1 = white noise (Brax's).
    noise_hold_steps: int = spec(
        1, ge=1, help="exploration noise held for this many policy decisions (decisions stay per step; 1 = white)"
    )
    # Normalised observations clipped to [-c, c] before both networks (skrl's RunningStandardScaler, which the
    # paper trained with, clips at 5; Brax does not clip).  Why: a feature that hardly varies in the first
    # batches gets a tiny running std, and when it does vary its normalised value is huge (observations.py
    # measured 2.9e4 for the previous residual before it was made to vary).  The privileged critic's container
    # height and velocity do not vary until the first lifts: without a clip its value loss averaged 1.3e8
    # (scaled units) over the first 2M steps (e7 in experiments/learning), its gradient filled the joint gradient
    # clip and the policy hardly moved (KL 2e-4 -> 8e-5).  None = no clip (Brax's, and the committed runs').
    observation_clip: float | None = spec(
        None, gt=0, help="normalised observations clipped to [-c, c] for both networks (skrl: 5; default none)"
    )
    # Policy mean equivariant under the task's left/right mirror (ours; crane_mjx.sim.symmetry): the network f
    # gives mean(o) = (f(o) + M_a f(M_o o)) / 2, so the mirrored situation gets exactly the mirrored residual and
    # every sample trains both sides.  Why: the simulated task is mirror-symmetric (scripts/diagnostics/
    # side_mirror.py: a right-side episode started as the mirror of a left-side one has the same observations
    # exactly until the hooks first touch, and the nominal controllers' sides agree), yet a trained MLP is far from
    # equivariant (|f(o) - M_a f(M_o o)| of the order of |f(o)|) and one seed's 6.7-point side gap was its own (it
    # swapped sides under the mirror: docs/research_log.md, 2026-12-20).  The std stays the network's.
    mirror_symmetric_policy: bool = spec(
        False, help="policy mean made equivariant under the left/right mirror (both sides act alike; ours)"
    )

    @property
    def dict_observation(self) -> bool:
        """Whether the networks read Brax's dict observation instead of the plain 78 values."""
        return self.critic_input or self.gate_policy or self.normalize_values or self.noise_hold_steps > 1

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
    # Critic warm-up (ours; learn/losses.py): the first critic_warmup_steps env steps train the value network
    # alone, the policy's parameters bit-identical (its gradient is zero, so Adam moves nothing); then a
    # fresh optimizer trains both.  Why: the actor otherwise learns from the first batch on, on normalised
    # advantages of a critic still far from its targets.
    critic_warmup_steps: int = spec(
        0, ge=0, help="env steps of value-only updates at the start, the policy unchanged (ours; default 0)"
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

    Under these settings three seeds of three lifted and held to 20.48M (99.6, 100 and 100 % of the fixed
    evaluation episodes from 16M on, experiments/learning/e18*), where the same without the window turned back
    down after 10M in two seeds of three (e13*) and ``paper_plain`` stayed near or below the nominal controller
    (experiments/training_cpu/native_paper_joint_full)."""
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


def evals_for(p: PPOConfig, remaining: int) -> int:
    """Brax num_evals for the ``remaining`` steps of a (resumed) run at the run's own evaluation interval;
    a fresh run gets its configured num_evals.  Without this a resumed run would spread its num_evals
    over the remaining steps and evaluate (and checkpoint) ever more often."""
    return max(2, round(remaining / eval_interval(p)) + 1)


def trained_steps(brax_kwargs: dict) -> int:
    """The env steps ``ppo.train(**brax_kwargs)`` trains for: Brax rounds num_timesteps up to whole training
    steps, the same number between every two evaluations."""
    k = brax_kwargs
    per_training_step = k["batch_size"] * k["unroll_length"] * k["num_minibatches"] * k["action_repeat"]
    intervals = max(k["num_evals"] - 1, 1)
    return math.ceil(k["num_timesteps"] / (intervals * per_training_step)) * intervals * per_training_step


def extend_run(cfg: TrainConfig, num_timesteps: int) -> TrainConfig:
    """The run's config with a new total step count (``--resume --num-timesteps``), same eval interval."""
    p = cfg.ppo
    return dataclasses.replace(
        cfg, ppo=dataclasses.replace(p, num_timesteps=num_timesteps, num_evals=evals_for(p, num_timesteps))
    )


def validate_train(cfg: TrainConfig, device_count: int = 1) -> TrainConfig:
    from crane_mjx.sim.config import validate

    if cfg.variant not in RRL_VARIANTS:
        raise ConfigError(
            f"variant must be one of {RRL_VARIANTS} (a configuration with a residual), got {cfg.variant!r}"
        )
    validate(cfg.env)
    fields.check(cfg.ppo, "ppo.")  # every PPO value's type and range, from the field definitions above
    p = cfg.ppo
    if p.network.normalize_values and not p.normalize_observations:
        raise ConfigError(
            "ppo.network.normalize_values needs ppo.normalize_observations = True (the return's statistics are "
            "kept by the observation normaliser)",
            key="ppo.network.normalize_values",
        )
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
    hold = cfg.env.residual.hold_steps
    if cfg.env.termination.episode_steps % hold:
        raise ConfigError(
            f"termination.episode_steps ({cfg.env.termination.episode_steps}) must be divisible by "
            f"residual.hold_steps ({hold}): Brax evaluates episode_steps // hold_steps decisions",
            key="residual.hold_steps",
        )
    return cfg


RETURN_KEY = "discounted_return"  # the observation entry whose running statistics normalise the values


def network_factory(net: NetworkConfig, reward_scaling: float = 1.0):
    """``network_factory`` for ppo.train: Brax PPO networks with the configured sizes.  ``reward_scaling``
    (the run's ppo.reward_scaling) is the unit of a normalised value network's output."""
    import jax

    from crane_mjx.learn._brax import ppo_networks

    # 'normal' (not Brax's default 'tanh_normal'): only that policy module honours init_noise_std and
    # mean_kernel_init; Brax's tanh_normal MLP ignores both silently.  The env clips actions to [-1, 1].
    kwargs = dict(
        policy_hidden_layer_sizes=net.policy_hidden,
        value_hidden_layer_sizes=net.value_hidden,
        distribution_type="normal",
        noise_std_type="scalar",
        init_noise_std=net.init_noise_std,
        mean_clip_scale=net.mean_clip_scale,
    )
    if net.zero_init_mean:
        kwargs["mean_kernel_init_fn"] = lambda: jax.nn.initializers.zeros
    if net.critic_input:
        kwargs.update(policy_obs_key="state", value_obs_key="privileged_state")
    make = functools.partial(ppo_networks.make_ppo_networks, **kwargs)

    def networks(*args, **kw):
        if net.observation_clip is not None:
            normalize = kw.get("preprocess_observations_fn", _identity)
            kw["preprocess_observations_fn"] = clipped(normalize, net.observation_clip)
        built = make(*args, **kw)
        if net.mirror_symmetric_policy:
            action_size = args[1] if len(args) > 1 else kw["action_size"]
            built = mirror_symmetric_policy(built, residual_space="tcp" if action_size == 3 else "joint")
        if net.gate_policy:
            built = gate_policy(built)
        if net.normalize_values:
            built = denormalized_values(built, reward_scaling)
        if net.noise_hold_steps > 1:
            built = held_noise(built)
        return built

    return networks


def _identity(obs, processor_params):
    return obs


def clipped(preprocess, clip: float):
    """Brax's observation preprocessing (the running normaliser) followed by a clip to [-clip, clip], on every
    entry of a dict observation."""
    import jax
    import jax.numpy as jnp

    def apply(obs, processor_params):
        return jax.tree_util.tree_map(lambda x: jnp.clip(x, -clip, clip), preprocess(obs, processor_params))

    return apply


def return_statistics(normalizer_params, reward_scaling: float):
    """(mean, std) of the discounted return in scaled reward units, from Brax's observation normaliser, with
    no gradient: the normalisation's constants, not parameters."""
    import jax

    mean = jax.lax.stop_gradient(normalizer_params.mean[RETURN_KEY][..., 0])
    std = jax.lax.stop_gradient(normalizer_params.std[RETURN_KEY][..., 0])
    return reward_scaling * mean, reward_scaling * std


def denormalized_values(networks, reward_scaling: float):
    """The value network's output v read as standardised: V = mean + std * v (``NetworkConfig.normalize_values``)."""
    from crane_mjx.learn._brax import brax_networks

    inner = networks.value_network

    def apply(processor_params, value_params, obs):
        mean, std = return_statistics(processor_params, reward_scaling)
        return mean + std * inner.apply(processor_params, value_params, obs)

    return networks.replace(value_network=brax_networks.FeedForwardNetwork(init=inner.init, apply=apply))


NOISE_KEY = "exploration_noise"  # the observation entry with the held exploration noise (noise_hold_steps > 1)
NOISE_SIZE = 7  # drawn for the largest action (7 joints); a 3-d TCP residual reads the first 3


def held_noise(networks):
    """PPO networks whose policy samples x = mean + std * obs['exploration_noise'] (``noise_hold_steps``): the
    policy's output carries the wrapper's noise as a third entry, which only sampling reads; the
    log-probability, entropy, mode and KL are those of the Gaussian (mean, std)."""
    from crane_mjx.learn._brax import brax_distribution, brax_networks

    inner = networks.policy_network

    def apply(processor_params, policy_params, obs):
        loc, std = inner.apply(processor_params, policy_params, obs)
        return loc, std, obs[NOISE_KEY][..., : loc.shape[-1]]

    class HeldNoiseNormal(brax_distribution.NormalDistribution):
        def create_dist(self, parameters):
            return super().create_dist(parameters[:2])

        def sample_no_postprocessing(self, parameters, seed):
            loc, std, eps = parameters
            return loc + std * eps

    return networks.replace(
        policy_network=brax_networks.FeedForwardNetwork(init=inner.init, apply=apply),
        parametric_action_distribution=HeldNoiseNormal(networks.parametric_action_distribution.param_size),
    )


def mirror_symmetric_policy(networks, residual_space: str = "joint"):
    """PPO networks whose policy mean is (f(o) + M_a f(M_o o)) / 2 (NetworkConfig.mirror_symmetric_policy): the
    observation's mirror on the raw observation, before the normaliser, so both halves see normalised inputs."""
    from crane_mjx.learn._brax import brax_networks
    from crane_mjx.sim.symmetry import mirror_action, mirror_observation

    inner = networks.policy_network

    def apply(processor_params, policy_params, obs):
        if isinstance(obs, dict):  # the policy reads 'state'; the other entries (gate, noise) are side-free
            mirrored = {**obs, "state": mirror_observation(obs["state"], residual_space)}
        else:
            mirrored = mirror_observation(obs, residual_space)
        loc, std = inner.apply(processor_params, policy_params, obs)
        loc_mirrored, _ = inner.apply(processor_params, policy_params, mirrored)
        return 0.5 * (loc + mirror_action(loc_mirrored, residual_space)), std

    return networks.replace(policy_network=brax_networks.FeedForwardNetwork(init=inner.init, apply=apply))


def gate_policy(networks):
    """PPO networks whose policy outputs mean 0 and a gradient-free std where obs['residual_active'] is 0."""
    import jax
    import jax.numpy as jnp

    from crane_mjx.learn._brax import brax_networks

    inner = networks.policy_network

    def apply(processor_params, policy_params, obs):
        loc, std = inner.apply(processor_params, policy_params, obs)
        on = jnp.asarray(obs["residual_active"], loc.dtype)
        return loc * on, on * std + (1.0 - on) * jax.lax.stop_gradient(std)

    return networks.replace(policy_network=brax_networks.FeedForwardNetwork(init=inner.init, apply=apply))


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
        network_factory=network_factory(p.network, p.reward_scaling),
        action_repeat=cfg.env.residual.hold_steps,
        max_devices_per_host=p.max_devices_per_host,
    )
