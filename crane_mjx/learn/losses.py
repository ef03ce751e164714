"""Our changes to Brax PPO's loss, installed for one ``ppo.train`` call (``installed``), Brax itself unchanged.

``value_only``: the critic warm-up (``PPOConfig.critic_warmup_steps``).  The loss is Brax's
``compute_ppo_loss`` with the policy's parameters behind ``stop_gradient``, so their gradient is exactly
zero: with Adam's moments starting at zero (a fresh optimizer in every ``ppo.train`` call), zero gradients
give zero updates, and gradient-norm clipping keeps zeros zero, so the policy's parameters come out of the
warm-up bit-identical (``tests/test_learning.py``) while the value network trains on the same batches, targets
and optimizer settings as later.  The reported ``total_loss`` is the value loss alone, what was minimised.

``normalize_values`` (``NetworkConfig.normalize_values``): the value network's output is standardised
(``ppo_config.denormalized_values``: V = mean + std * v) and its loss is Brax's divided by std^2, i.e.
taken on (target - V) / std = (target - mean) / std - v, skrl's normalised value loss.  ``v_loss`` stays
Brax's (scaled reward units, comparable across runs); ``v_loss_normalized`` is the one minimised.

Brax's ``train`` binds ``ppo_losses.compute_ppo_loss`` (with ``functools.partial``) when it is called, so
replacing the module attribute for the duration of the call is enough; ``installed`` puts it back after.
"""

from __future__ import annotations

import contextlib


def changed_loss(brax_loss, *, value_only: bool, normalize_values: bool):
    """Brax's PPO loss with our changes: the policy's gradient stopped (``value_only``), the value loss in
    standardised units (``normalize_values``)."""
    import jax

    from crane_mjx.learn.ppo_config import return_statistics

    def loss(params, normalizer_params, data, rng, **kwargs):
        if value_only:
            params = params.replace(policy=jax.lax.stop_gradient(params.policy))
        _, metrics = brax_loss(params, normalizer_params, data, rng, **kwargs)
        v_loss = metrics["v_loss"]
        if normalize_values:
            _, std = return_statistics(normalizer_params, kwargs.get("reward_scaling", 1.0))
            v_loss = v_loss / std**2
            metrics = {**metrics, "v_loss_normalized": v_loss}
        total = v_loss if value_only else metrics["policy_loss"] + metrics["entropy_loss"] + v_loss
        return total, {**metrics, "total_loss": total}

    return loss


def value_only_loss(brax_loss):
    """Brax's PPO loss with the policy's gradient stopped: only the value network learns."""
    return changed_loss(brax_loss, value_only=True, normalize_values=False)


@contextlib.contextmanager
def installed(*, value_only: bool = False, normalize_values: bool = False):
    """Brax PPO's loss, changed as asked, for the ``ppo.train`` calls made inside the block."""
    from crane_mjx.learn._brax import ppo_losses

    original = ppo_losses.compute_ppo_loss
    if value_only or normalize_values:
        ppo_losses.compute_ppo_loss = changed_loss(original, value_only=value_only, normalize_values=normalize_values)
    try:
        yield
    finally:
        ppo_losses.compute_ppo_loss = original
