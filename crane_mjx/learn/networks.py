"""The PPO networks: Brax's policy and value MLPs (``brax.training.agents.ppo.networks``) with the changes that
``NetworkConfig`` switches on, each a function from Brax PPO networks to Brax PPO networks.

``network_factory(net)`` is what ``brax.training.agents.ppo.train`` takes as ``network_factory``. JAX and Brax
are imported inside the functions, as everywhere in ``crane_mjx.learn``, so that the command line is checked
before JAX starts.
"""

from __future__ import annotations

import functools


def network_factory(net):
    """``network_factory`` for ppo.train: Brax PPO networks with the sizes and changes of ``net``, a
    ``ppo_config.NetworkConfig`` (which imports this module)."""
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
        activation=hidden_activation(net.activation),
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
        return built

    return networks


def swish_via_tanh(x):
    """swish(x) = x * sigmoid(x), with sigmoid(x) written as (1 + tanh(x / 2)) / 2: the same function (to float32
    rounding) built from XLA's tanh kernel instead of its logistic.  It asks whether the logistic is what makes
    swish dearer than tanh in a CPU's PPO update; it is not: this costs what swish costs (docs/performance.md)."""
    import jax.numpy as jnp

    return x * (0.5 + 0.5 * jnp.tanh(0.5 * x))


def hidden_activation(name: str):
    """The hidden layers' nonlinearity named by ``NetworkConfig.activation``."""
    from flax import linen

    if name == "swish_tanh":
        return swish_via_tanh
    return getattr(linen, name)


def _identity(obs, processor_params):
    return obs


def clipped(preprocess, clip: float):
    """Brax's observation preprocessing (the running normaliser) followed by a clip to [-clip, clip], on every
    entry of a dict observation (``NetworkConfig.observation_clip``)."""
    import jax
    import jax.numpy as jnp

    def apply(obs, processor_params):
        return jax.tree_util.tree_map(lambda x: jnp.clip(x, -clip, clip), preprocess(obs, processor_params))

    return apply


def mirror_symmetric_policy(networks, residual_space: str = "joint"):
    """PPO networks whose policy mean is (f(o) + M_a f(M_o o)) / 2 (``NetworkConfig.mirror_symmetric_policy``):
    the observation's mirror on the raw observation, before the normaliser, so both halves see normalised
    inputs."""
    from crane_mjx.learn._brax import brax_networks
    from crane_mjx.sim.symmetry import mirror_action, mirror_observation

    inner = networks.policy_network

    def apply(processor_params, policy_params, obs):
        if isinstance(obs, dict):  # the policy reads 'state'; the other entries (the gate) are side-free
            mirrored = {**obs, "state": mirror_observation(obs["state"], residual_space)}
        else:
            mirrored = mirror_observation(obs, residual_space)
        loc, std = inner.apply(processor_params, policy_params, obs)
        loc_mirrored, _ = inner.apply(processor_params, policy_params, mirrored)
        return 0.5 * (loc + mirror_action(loc_mirrored, residual_space)), std

    return networks.replace(policy_network=brax_networks.FeedForwardNetwork(init=inner.init, apply=apply))


def gate_policy(networks):
    """PPO networks whose policy outputs mean 0 and a gradient-free std where obs['residual_active'] is 0
    (``NetworkConfig.gate_policy``)."""
    import jax
    import jax.numpy as jnp

    from crane_mjx.learn._brax import brax_networks

    inner = networks.policy_network

    def apply(processor_params, policy_params, obs):
        loc, std = inner.apply(processor_params, policy_params, obs)
        on = jnp.asarray(obs["residual_active"], loc.dtype)
        return loc * on, on * std + (1.0 - on) * jax.lax.stop_gradient(std)

    return networks.replace(policy_network=brax_networks.FeedForwardNetwork(init=inner.init, apply=apply))
