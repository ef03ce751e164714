"""The paper's trainer as a second opinion: skrl's JAX PPO (the paper trained with skrl in Isaac Lab) on our
env, with Isaac Lab's skrl PPO settings, judged by the same fixed evaluation episodes as our Brax runs.

    pip install -e '.[skrl]'
    python -m crane_mjx.skrl_ppo --logdir runs/skrl_paper --num-timesteps 10240000 --num-evals 6

The env, the residual (joint space, every control step), the observation, the reward, the episodes, γ and λ
and the policy's layer widths are the ``paper_plain`` preset's (``--preset`` picks another); the PPO details are
skrl's with the values of Isaac Lab's skrl PPO config for its Franka lift task
(``isaaclab_tasks/manager_based/manipulation/lift/config/franka/agents/skrl_ppo_cfg.yaml``), ``ISAACLAB_PPO``
below, except the entropy bonus, 0 (skrl's default), the reward scale, the preset's ``reward_scaling``, and the
policy's mean layer, zero at the start (``zero_output_layer``: the residual starts at zero, as in our runs).
An evaluation every ``num_timesteps / (num_evals - 1)`` env steps runs the deterministic policy (skrl's
observation standardiser and the Gaussian's mean, clipped to the action box) on the preset's fixed
evaluation episodes with Brax's evaluator, as ``crane_mjx.train`` does; the run directory holds a
``config.json`` (the preset's, with skrl's PPO settings in Brax's names: ``recorded_config``),
``train_summary.json``, ``training_curve.png`` and ``tb/`` tags as a Brax run does, so
``python -m crane_mjx.diagnose`` and ``crane_mjx.curves`` read it; ``skrl_config.json`` is the skrl
configuration and ``skrl/`` skrl's own logs.  No resume: a stopped run starts again.
"""

from __future__ import annotations

import argparse
import collections
import copy
import dataclasses
import logging
import math
import pathlib
import sys

import crane_mjx  # noqa: F401  (XLA flags before JAX)
from crane_mjx import _xla, cli, files
from crane_mjx.errors import ConfigError, UserError

# skrl's PPO settings of Isaac Lab's Franka lift task (skrl_ppo_cfg.yaml there), in skrl 2's names
ISAACLAB_PPO = {
    "rollouts": 24,
    "learning_epochs": 8,
    "mini_batches": 4,
    "learning_rate": 1.0e-4,
    "learning_rate_scheduler": "KLAdaptiveLR",
    "learning_rate_scheduler_kwargs": {"kl_threshold": 0.01},
    "observation_preprocessor": "RunningStandardScaler",  # Isaac Lab's state_preprocessor (skrl 1's name)
    "value_preprocessor": "RunningStandardScaler",
    "grad_norm_clip": 1.0,
    "ratio_clip": 0.2,
    "value_clip": 0.2,  # with Isaac Lab's clip_predicted_values: True
    "entropy_loss_scale": 0.0,  # Isaac Lab's lift task: 0.001; skrl's default and the issue's: 0
    "value_loss_scale": 2.0,
    "kl_threshold": 0.0,
    "time_limit_bootstrap": False,
}
INITIAL_LOG_STD = 0.0  # std 1 (Isaac Lab's skrl configs; skrl's Gaussian policy)
ACTIVATION = "elu"  # Isaac Lab's skrl configs
SCALER_CLIP = 5.0  # skrl's RunningStandardScaler clips standardised observations to [-5, 5] (its default)
TRAIN_EPISODE_WINDOW = 100  # training episodes averaged in a train_episode/* row, as Brax's EpisodeMetricsLogger


def runner_config(cfg, logdir: pathlib.Path, timesteps: int, seed: int) -> dict:
    """skrl's Runner configuration for a TrainConfig's env and formulation (see the module docstring)."""
    p = cfg.ppo
    layers = list(p.network.policy_hidden)
    agent = dict(ISAACLAB_PPO, **{"class": "PPO", "discount_factor": p.discounting, "gae_lambda": p.gae_lambda})
    agent["rewards_shaper_scale"] = p.reward_scaling
    agent["experiment"] = {
        "directory": str(logdir),
        "experiment_name": "skrl",
        "write_interval": "auto",
        "checkpoint_interval": 0,  # our evaluations, not skrl's checkpoints, mark the run's progress
    }
    return {
        "seed": seed,
        "models": {
            "separate": True,
            "policy": {
                "class": "GaussianMixin",
                "clip_actions": False,
                "clip_log_std": True,
                "min_log_std": -20.0,
                "max_log_std": 2.0,
                "initial_log_std": INITIAL_LOG_STD,
                "network": [{"name": "net", "input": "OBSERVATIONS", "layers": layers, "activations": ACTIVATION}],
                "output": "ACTIONS",
            },
            "value": {
                "class": "DeterministicMixin",
                "clip_actions": False,
                "network": [{"name": "net", "input": "OBSERVATIONS", "layers": layers, "activations": ACTIVATION}],
                "output": "ONE",
            },
        },
        "memory": {"class": "RandomMemory", "memory_size": -1},
        "agent": agent,
        "trainer": {"class": "SequentialTrainer", "timesteps": timesteps, "disable_progressbar": True},
    }


def recorded_config(cfg):
    """The run's ``config.json``: the preset's env, episodes and evaluations, with the PPO and network settings
    skrl trains by written in Brax's names where Brax has the same setting (the layer widths of both
    networks, elu, std 1, observations clipped at skrl's 5, 24 steps per env per update in 4 minibatches of
    a quarter of the envs, 8 passes, lr 1e-4 under the KL-adaptive schedule, no entropy bonus, the value
    clip), so a reader of the run directory sees what trained.  skrl's value-loss scale and its optimiser
    details have no Brax field: ``skrl_config.json`` holds them."""
    p, a = cfg.ppo, ISAACLAB_PPO
    network = dataclasses.replace(
        p.network,
        value_hidden=p.network.policy_hidden,  # runner_config gives both models the policy's widths
        activation=ACTIVATION,
        init_noise_std=math.exp(INITIAL_LOG_STD),
        observation_clip=SCALER_CLIP,
    )
    ppo = dataclasses.replace(
        p,
        network=network,
        learning_rate=a["learning_rate"],
        learning_rate_schedule="ADAPTIVE_KL",
        desired_kl=a["learning_rate_scheduler_kwargs"]["kl_threshold"],
        entropy_cost=a["entropy_loss_scale"],
        unroll_length=a["rollouts"],
        num_minibatches=a["mini_batches"],
        batch_size=max(1, p.num_envs // a["mini_batches"]),
        num_updates_per_batch=a["learning_epochs"],
        clipping_epsilon=a["ratio_clip"],
        clipping_epsilon_value=a["value_clip"],
        max_grad_norm=a["grad_norm_clip"],
    )
    return dataclasses.replace(cfg, ppo=ppo)


def zero_output_layer(params):
    """The policy's parameters with its mean layer (the last of skrl's ``net_container``) at zero: the residual
    starts at zero, u = u_nor, as the method asks and as our Brax networks start (``zero_init_mean``);
    skrl's initialisation would start from a random residual (31.6 % eval success at step 0 for the paper
    preset where the nominal controller has 77.0 %)."""
    import jax.numpy as jnp

    layers = params["params"]["net_container"]
    last = max(layers, key=lambda name: int(name.rsplit("_", 1)[1]))
    zeroed = {**layers, last: {k: jnp.zeros_like(v) for k, v in layers[last].items()}}
    return {**params, "params": {**params["params"], "net_container": zeroed}}


class _BatchedEnv:
    """What skrl's Playground wrapper reads: a batched ``reset(keys)``/``step(state, action)`` with the
    observation and action sizes and the env count."""

    def __init__(self, wrapped, num_envs: int):
        self._wrapped, self.num_envs = wrapped, num_envs
        self.observation_size, self.action_size = wrapped.observation_size, wrapped.action_size

    @property
    def unwrapped(self):
        return self

    def reset(self, keys):
        return self._wrapped.reset(keys)

    def step(self, state, action):
        return self._wrapped.step(state, action)


def deterministic_policy(model, clip_threshold: float, epsilon: float):
    """Brax's ``make_policy`` for the evaluator: params = (policy params, (running mean, running variance))
    -> obs -> the Gaussian's mean on the standardised observation, clipped to the action box."""
    import jax.numpy as jnp

    def make_policy(params, deterministic=True):
        policy_params, (mean, variance) = params

        def policy(obs, key):
            x = jnp.clip((obs - mean) / (jnp.sqrt(variance) + epsilon), -clip_threshold, clip_threshold)
            actions, _ = model.apply(policy_params, {"observations": x, "states": None}, "policy")
            return jnp.clip(actions, -1.0, 1.0), {}

        return policy

    return make_policy


def _episode_means(finished: collections.deque) -> dict:
    rows = list(finished)
    return {f"episode/{k}": float(sum(r[k] for r in rows) / len(rows)) for k in rows[0]}


def train(cfg, logdir: pathlib.Path, *, progress: bool = True, command: str = "") -> dict:
    """Train with skrl and evaluate as planned; returns the summary written to ``train_summary.json``."""
    _xla.enable_compilation_cache()
    import jax
    import numpy as np
    import skrl
    from skrl import config as skrl_config
    from skrl.envs.wrappers.jax import wrap_env
    from skrl.utils.runner.jax import Runner

    from crane_mjx.learn import checkpoint
    from crane_mjx.learn._brax import acting
    from crane_mjx.learn.ppo_config import NetworkConfig, eval_env_config, eval_interval
    from crane_mjx.learn.progress import Logger
    from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training
    from crane_mjx.sim.env import CraneLiftEnv

    p = cfg.ppo
    skrl.logger.setLevel(logging.WARNING)
    skrl_config.jax.backend = "jax"
    skrl_config.jax.key = p.seed
    skrl_config.jax.device = jax.devices()[0]
    env = wrap_for_brax_training(CraneLiftEnv(cfg.env), network=NetworkConfig())  # the plain 78 observations
    wrapped = wrap_env(_BatchedEnv(env, p.num_envs), wrapper="playground", verbose=False)
    iterations = -(-p.num_timesteps // p.num_envs)
    skrl_cfg = runner_config(cfg, logdir, iterations, p.seed)
    checkpoint.write_config(logdir, recorded_config(cfg))
    files.write_json(logdir / "skrl_config.json", skrl_cfg)
    runner = Runner(wrapped, copy.deepcopy(skrl_cfg))
    agent = runner.agent
    agent.policy.state_dict = agent.policy.state_dict.replace(params=zero_output_layer(agent.policy.state_dict.params))
    scaler = agent._observation_preprocessor
    evaluator = acting.Evaluator(
        wrap_for_brax_training(FixedEpisodes(CraneLiftEnv(eval_env_config(cfg)), p.eval_seed), network=NetworkConfig()),
        deterministic_policy(agent.policy, scaler.clip_threshold, scaler.epsilon),
        num_eval_envs=p.num_eval_envs,
        episode_length=cfg.env.termination.episode_steps,
        action_repeat=1,
        key=jax.random.PRNGKey(p.eval_seed),
    )
    logger = Logger(logdir, cfg, 0, progress=progress, command=command)

    def evaluate(step: int) -> None:
        params = (agent.policy.state_dict.params, (scaler.running_mean, scaler.running_variance))
        # the exploring policy's std, under Brax's name (crane_mjx.diagnose); skrl logs its losses in skrl/
        log_std = [
            leaf
            for path, leaf in jax.tree_util.tree_flatten_with_path(params[0])[0]
            if "log_std" in jax.tree_util.keystr(path)
        ]
        training = {"training/policy_dist_mean_std": float(np.mean(np.exp(np.asarray(log_std[0]))))} if log_std else {}
        metrics = evaluator.run_evaluation(params, training_metrics=training)
        logger.progress_fn(step, metrics)

    interval = eval_interval(p)
    finished: collections.deque = collections.deque(maxlen=TRAIN_EPISODE_WINDOW)
    keys = ("sum_reward", "length", "success_at_done", "residual_tcp_vz", "residual_applied")
    next_eval, next_train_log = 0.0, p.training_metrics_steps
    agent.enable_training_mode(True)
    observations, _ = wrapped.reset()
    try:
        for it in range(iterations):
            step = it * p.num_envs
            if step >= next_eval:
                evaluate(step)
                next_eval += interval
            agent.pre_interaction(timestep=it, timesteps=iterations)
            actions, _ = agent.act(observations, None, timestep=it, timesteps=iterations)
            next_observations, rewards, terminated, truncated, infos = wrapped.step(actions)
            agent.record_transition(
                observations=observations,
                states=None,
                actions=actions,
                rewards=rewards,
                next_observations=next_observations,
                next_states=None,
                terminated=terminated.astype(bool),  # the env's done flags are floats; skrl's memory keeps bools
                truncated=truncated.astype(bool),
                infos=infos,
                timestep=it,
                timesteps=iterations,
            )
            agent.post_interaction(timestep=it, timesteps=iterations)
            observations = next_observations
            done = np.asarray(infos["episode_done"]) > 0
            if done.any():
                sums = {k: np.asarray(infos["episode_metrics"][k])[done] for k in keys}
                finished.extend({k: float(sums[k][i]) for k in keys} for i in range(int(done.sum())))
            if step + p.num_envs >= next_train_log and finished:
                logger.progress_fn(step + p.num_envs, _episode_means(finished))
                next_train_log += p.training_metrics_steps
        evaluate(iterations * p.num_envs)
    finally:
        logger.close()
    return logger.write_summary()


def main(argv=None) -> int:
    from crane_mjx.learn.ppo_config import RRL_VARIANTS, TRAIN_PRESETS, validate_train

    p = cli.ArgumentParser(
        prog="python -m crane_mjx.skrl_ppo", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--logdir", type=pathlib.Path, required=True, help="the run directory (must not hold a run)")
    p.add_argument(
        "--preset",
        choices=sorted(TRAIN_PRESETS),
        default="paper_plain",
        help="env and formulation (default paper_plain)",
    )
    p.add_argument("--variant", choices=RRL_VARIANTS, default="tracking_antiswing_rrl", help="RRL configuration")
    p.add_argument("--backend", choices=cli.BACKEND_CHOICES, default="auto", help=cli.BACKEND_HELP)
    p.add_argument("--num-timesteps", type=int, default=10_240_000, help="env steps (default 10,240,000)")
    p.add_argument("--num-evals", type=int, default=6, help="evaluations, the first at step 0 (default 6)")
    p.add_argument("--num-envs", type=int, default=None, help="parallel envs (default: the preset's)")
    p.add_argument("--num-eval-envs", type=int, default=None, help="evaluation episodes (default: the preset's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override an env config value")
    p.add_argument("--seed", type=int, default=0, help="seed of skrl and of the envs (default 0)")
    p.add_argument("--no-progress", action="store_true", help="no status lines between evaluations")
    args = p.parse_args(argv)
    from crane_mjx.fields import parse_set, replace
    from crane_mjx.learn import checkpoint
    from crane_mjx.provenance import command_line

    try:
        cfg = TRAIN_PRESETS[args.preset](args.variant)
        env_changes = dict(parse_set(item) for item in args.set)
        env_changes["backend"] = cli.resolve_backend(args.backend)  # recorded in the run's config.json
        ppo_changes = {"num_timesteps": args.num_timesteps, "num_evals": args.num_evals, "seed": args.seed}
        if args.num_envs is not None:
            ppo_changes["num_envs"] = args.num_envs
        if args.num_eval_envs is not None:
            ppo_changes["num_eval_envs"] = args.num_eval_envs
        cfg = dataclasses.replace(cfg, env=replace(cfg.env, **env_changes), ppo=replace(cfg.ppo, **ppo_changes))
        validate_train(cfg)
        if cfg.env.residual.hold_steps != 1:
            raise ConfigError("skrl_ppo runs one decision per control step: residual.hold_steps must be 1")
        if cfg.ppo.network.dict_observation:
            raise ConfigError(
                "skrl_ppo trains on the plain 78 observations: no gated policy, privileged critic, value "
                "normalisation or held noise"
            )
        if (args.logdir / checkpoint.CONFIG_FILE).exists():
            raise ConfigError(f"{args.logdir} already holds a run; choose another --logdir")
        try:
            import skrl  # noqa: F401
        except ImportError as err:
            raise UserError("skrl is not installed: pip install -e '.[skrl]'") from err
    except UserError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    summary = train(cfg, args.logdir, progress=not args.no_progress, command=command_line("crane_mjx.skrl_ppo", argv))
    best = max((h for h in summary["history"] if h.get("success") is not None), key=lambda h: h["success"])
    print(
        f"done: {summary['env_steps']:,d} env steps; best eval success {100 * best['success']:.1f} % "
        f"at {best['step']:,d}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
