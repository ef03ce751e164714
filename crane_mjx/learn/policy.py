"""Load a trained residual policy as a jitted, deterministic function -- no training state needed.

from crane_mjx.learn import policy
pi = policy.load("experiments/policies/tracking_antiswing_rrl")   # run dir, checkpoints/ or <step>/
action = pi(obs)            # obs (78,) or (B, 78) -> residual action in [-1, 1]^7 (or ^3, residual.space tcp)
pi.env_config, pi.step, pi.metrics

``load(..., sampled=True)`` gives the exploring policy that PPO trains instead of its mean: ``pi.fn(obs, keys)``
with one PRNG key per row of obs (B, 78), the residual drawn from the policy's squashed Gaussian.  Why: PPO
improves the sampled policy, and a deployed controller runs the mean; the two on the same episodes say whether
the mean acts as the trained policy does (docs/research_log.md has the committed runs' comparison).
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any

from crane_mjx.errors import ConfigError
from crane_mjx.learn import checkpoint


@dataclasses.dataclass
class Policy:
    fn: Any  # jitted obs -> action (sampled: (obs, keys) -> action, one key per row)
    params: Any
    step: int
    metrics: dict
    train_config: Any
    path: pathlib.Path
    sampled: bool = False  # actions drawn from the policy's distribution, not its mean
    mirror: str = "off"  # MIRROR_MODES: the policy as trained, through the left/right mirror, or both averaged

    @property
    def env_config(self):
        return self.train_config.env

    def __call__(self, obs, keys=None):
        return self.fn(obs) if keys is None else self.fn(obs, keys)


MIRROR_MODES = ("off", "mirrored", "averaged")


def with_mirror(policy: Policy, mode: str) -> Policy:
    """The policy seen through the task's left/right mirror (``crane_mjx.sim.symmetry``): 'mirrored' acts on a
    situation as the policy acts on its mirror image, M_a pi(M_o o), so a left episode gets the policy's
    right-side behaviour and the other way round; 'averaged' is (pi(o) + M_a pi(M_o o)) / 2, a policy that acts
    alike on both sides (what ``NetworkConfig.mirror_symmetric_policy`` trains).  'off': the policy itself."""
    import jax

    from crane_mjx.sim.symmetry import mirror_action, mirror_observation

    if mode not in MIRROR_MODES:
        raise ConfigError(f"mirror mode must be one of {', '.join(MIRROR_MODES)}, got {mode!r}")
    if mode == "off":
        return policy
    if mode == "averaged" and policy.sampled:
        raise ConfigError("an averaged mirror of the exploring policy is not the policy's distribution: use its mean")
    space = policy.env_config.residual.space
    inner = policy.fn

    def through_mirror(obs, *keys):  # keys: the sampled policy's, one per row
        return mirror_action(inner(mirror_observation(obs, space), *keys), space)

    if mode == "mirrored":
        fn = jax.jit(through_mirror)
    else:
        fn = jax.jit(lambda obs: 0.5 * (inner(obs) + through_mirror(obs)))
    return dataclasses.replace(policy, fn=fn, mirror=mode)


def build_networks(train_cfg):
    """Brax PPO networks of a training config (sizes, action space, privileged critic)."""
    from crane_mjx.learn._brax import running_statistics
    from crane_mjx.learn.networks import network_factory
    from crane_mjx.learn.wrappers import observation_size
    from crane_mjx.sim.config import action_size

    factory = network_factory(train_cfg.ppo.network)
    preprocess = running_statistics.normalize if train_cfg.ppo.normalize_observations else (lambda x, y: x)
    # action: 7 joint velocities, or 3 TCP velocity components (residual.space)
    return factory(
        observation_size(train_cfg.ppo.network),
        action_size(train_cfg.env.residual),
        preprocess_observations_fn=preprocess,
    )


def param_template(networks, network=None):
    """(normaliser, policy, value) parameters shaped for ``networks``, built for NetworkConfig ``network``."""
    import jax
    import jax.numpy as jnp

    from crane_mjx.learn._brax import running_statistics, specs
    from crane_mjx.learn.wrappers import observation_size

    size = observation_size(network)
    spec = (
        specs.Array((size,), jnp.dtype("float32"))
        if isinstance(size, int)
        else {k: specs.Array(v, jnp.dtype("float32")) for k, v in size.items()}
    )
    key = jax.random.PRNGKey(0)
    normalizer = running_statistics.init_state(spec)
    return normalizer, networks.policy_network.init(key), networks.value_network.init(key)


def inference_fn(networks, params, network=None, sampled: bool = False):
    """Jitted deterministic obs (78,) or (B, 78) -> action from the paper's 78 observations alone; with
    ``sampled``, (obs (B, 78), keys (B,)) -> an action drawn per row with its own key (a row's draw does not
    depend on the other rows).

    A privileged critic's input is not needed; a gated policy (NetworkConfig.gate_policy) runs ungated:
    outside the residual's segments the env ignores the action anyway."""
    import jax
    import jax.numpy as jnp

    from crane_mjx.learn._brax import ppo_networks
    from crane_mjx.learn.wrappers import observation_size

    make_policy = ppo_networks.make_inference_fn(networks)
    policy = make_policy((params[0], params[1]), deterministic=not sampled)
    size = observation_size(network)

    def policy_input(obs):
        if isinstance(size, int):
            return obs
        # the policy reads 'state' only; the critic's input is a placeholder
        obs_dict = {k: jnp.zeros(obs.shape[:-1] + v) for k, v in size.items()}
        obs_dict["state"] = obs
        if "residual_active" in obs_dict:
            obs_dict["residual_active"] = jnp.ones(obs.shape[:-1] + (1,))
        return obs_dict

    if sampled:

        @jax.jit
        def act_sampled(obs, keys):
            return jax.vmap(lambda o, k: policy(o, k)[0])(policy_input(obs), keys)

        return act_sampled

    key = jax.random.PRNGKey(0)  # unused by the deterministic policy

    @jax.jit
    def act(obs):
        action, _ = policy(policy_input(obs), key)
        return action

    return act


def load(path: str | pathlib.Path, which: str = "best", sampled: bool = False) -> Policy:
    """Deterministic policy of a run: ``which`` = 'best' (default), 'latest' or a step number; ``sampled``:
    the exploring policy instead (module docstring)."""
    logdir, step = checkpoint.resolve(path, which)
    train_cfg = checkpoint.read_config(logdir)
    net = train_cfg.ppo.network
    networks = build_networks(train_cfg)
    params, meta = checkpoint.restore(logdir, step, param_template(networks, net))
    return Policy(
        fn=inference_fn(networks, params, net, sampled),
        params=params,
        step=step,
        metrics=meta.get("metrics", {}),
        train_config=train_cfg,
        path=logdir,
        sampled=sampled,
    )
