"""Brax's evaluator on a run's fixed evaluation episodes, deterministic and stochastic, and the nominal controller
with a policy's exploration noise: one helper for ``stochastic_vs_deterministic.py`` and
``reward_along_walk.py``.  Not a script of its own."""

import functools

import jax
import jax.numpy as jnp

from crane_mjx.learn._brax import acting, ppo_networks
from crane_mjx.learn.wrappers import FixedEpisodes, wrap_for_brax_training
from crane_mjx.sim.env import CraneLiftEnv


def evaluators(env_cfg, ppo_cfg, networks) -> dict:
    """{True: deterministic, False: stochastic} evaluators of ``networks`` on the ``ppo_cfg.num_eval_envs``
    fixed episodes of seed ``ppo_cfg.eval_seed`` (the training evaluations' episodes) under ``env_cfg``."""
    make_policy = ppo_networks.make_inference_fn(networks)

    def evaluator(deterministic: bool):
        env = wrap_for_brax_training(FixedEpisodes(CraneLiftEnv(env_cfg), ppo_cfg.eval_seed), network=ppo_cfg.network)
        return acting.Evaluator(
            env,
            functools.partial(make_policy, deterministic=deterministic),
            num_eval_envs=ppo_cfg.num_eval_envs,
            episode_length=env_cfg.termination.episode_steps,
            action_repeat=env_cfg.residual.hold_steps,
            key=jax.random.PRNGKey(1),
        )

    return {True: evaluator(True), False: evaluator(False)}


def zero_mean(policy_params):
    """The policy with its mean layer (Brax's ``Dense_0`` after the MLP) at zero: the nominal controller plus the
    policy's exploration noise."""

    def zero(path, leaf):
        return jnp.zeros_like(leaf) if "'Dense_0'" in jax.tree_util.keystr(path) else leaf

    return jax.tree_util.tree_map_with_path(zero, policy_params)
