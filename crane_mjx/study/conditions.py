"""What a configuration of the study is: the env config it runs (the paper's task, the controller of the
configuration, the conditions a policy was trained under), the policy it loads, the batch it runs in.
Shared by the evaluation, the sweep, the renderer, the notebooks and the scripts; no JAX at import."""

from __future__ import annotations

from crane_mjx.errors import ConfigError
from crane_mjx.fields import replace
from crane_mjx.sim.config import PRESETS, EnvConfig, validate


def eval_env_config(
    policy=None,
    antiswing: bool | None = None,
    scale_range=(0.5, 1.5),
    episode_steps: int | None = None,
    backend: str = "mjx",
    overrides: dict | None = None,
) -> EnvConfig:
    """The paper's task with the controller of the configuration (nominal or the policy's variant), simulated by
    ``backend`` (whatever back-end a policy was trained with; ``auto``: the machine's, ``cli.resolve_backend``);
    ``overrides`` (dotted keys) change it further (perception, hydraulics: conditions the study's episodes are
    run under)."""
    from crane_mjx.cli import resolve_backend

    if policy is None:
        cfg = PRESETS["tracking_antiswing" if antiswing in (None, True) else "tracking"]()
    else:
        variant = policy.train_config.variant
        check_antiswing(variant, antiswing)
        # the policy's residual and the conditions it was trained under (actuators, perception); overrides
        # change the conditions (the study runs every policy under each)
        cfg = replace(
            PRESETS[variant](),
            residual=policy.env_config.residual,
            model_path=policy.env_config.model_path,
            actuator=policy.env_config.actuator,
            perception=policy.env_config.perception,
        )
    changes = {"randomization.scale_range": tuple(scale_range), "backend": resolve_backend(backend)}
    if episode_steps is not None:
        changes["termination.episode_steps"] = episode_steps
    changes.update(overrides or {})
    return validate(replace(cfg, **changes))


def conditions_of(cfg: EnvConfig) -> dict:
    """The conditions of an env beyond the paper's task (actuators, perception), as overrides for another env
    config: a nominal controller compared with a policy runs under the policy's conditions."""
    return {"actuator": cfg.actuator, "perception": cfg.perception}


def check_antiswing(variant: str, antiswing: bool | None) -> None:
    """ConfigError if ``--antiswing`` contradicts a policy's variant (its nominal controller)."""
    if antiswing is not None and antiswing != PRESETS[variant]().antiswing.enabled:
        raise ConfigError(
            f"--antiswing {'on' if antiswing else 'off'} contradicts the policy's variant "
            f"{variant!r} (residual policies are trained for one nominal controller)"
        )


def configuration_name(cfg: EnvConfig) -> str:
    return "tracking" + ("_antiswing" if cfg.antiswing.enabled else "") + ("_rrl" if cfg.residual.enabled else "")


MAX_DEFAULT_BATCH = 150  # envs at once on CPU: larger batches do not run faster there (docs/performance.md)


def default_batch(episodes: int) -> int:
    """The fewest batches of at most MAX_DEFAULT_BATCH envs, as equal as possible (300 -> 2 x 150, 200 -> 2 x 100,
    302 -> 3 x 101 with one filler slot: the runner fills a short last batch)."""
    batches = -(-episodes // MAX_DEFAULT_BATCH)
    return -(-episodes // batches)


def check_episodes(episodes: int, batch_size: int | None, flag: str = "--episodes") -> int:
    """The batch size to run ``episodes`` with; ConfigError naming ``flag`` for a bad count."""
    if episodes < 1:
        raise ConfigError(f"{flag} must be >= 1, got {episodes}")
    if batch_size is not None and batch_size < 1:
        raise ConfigError(f"--batch-size must be >= 1, got {batch_size}")
    return min(batch_size, episodes) if batch_size is not None else default_batch(episodes)


def load_policy(path, which: str = "best", antiswing: bool | None = None, sampled: bool = False):
    """The policy of a run (``which``: best, latest or a step; ``sampled``: its actions drawn, not its mean);
    ``antiswing`` (if given) is checked against the run's config.json before the networks are built and
    compiled."""
    from crane_mjx.learn import checkpoint
    from crane_mjx.learn import policy as policy_lib

    logdir, step = checkpoint.resolve(path, which)
    check_antiswing(checkpoint.read_config(logdir).variant, antiswing)
    return policy_lib.load(logdir, str(step), sampled=sampled)


def load_onnx_policy(folder, antiswing: bool | None = None):
    """An exported ONNX policy folder (``crane_mjx.export --format onnx``) as a policy of the study: its action
    computed by onnxruntime (``crane_mjx.deploy``) through a host callback from inside the jitted rollout, its
    config the training config recorded in ``policy_io.json``."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from crane_mjx import deploy
    from crane_mjx.learn import checkpoint
    from crane_mjx.learn.policy import Policy
    from crane_mjx.learn.ppo_config import TrainConfig

    try:
        runtime = deploy.ResidualPolicy(folder)
    except deploy.DeployError as err:
        raise ConfigError(f"--policy-onnx: {err}") from err
    train_cfg = checkpoint.config_from_dict(TrainConfig, runtime.io["training_config"])
    check_antiswing(train_cfg.variant, antiswing)
    size = runtime.action_size

    def act(obs):
        def host(x):
            return runtime.action(np.asarray(x, np.float32))

        shape = jax.ShapeDtypeStruct(obs.shape[:-1] + (size,), jnp.float32)
        return jax.pure_callback(host, shape, obs, vmap_method="broadcast_all")

    return Policy(fn=act, params=None, step=runtime.io["step"], metrics={}, train_config=train_cfg, path=folder)
