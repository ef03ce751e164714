"""Our changes to Brax PPO's loss, installed for one ``ppo.train`` call (``installed``), Brax itself unchanged.

``value_only``: the critic warm-up (``PPOConfig.critic_warmup_steps``).  The loss is Brax's
``compute_ppo_loss`` with the policy's parameters behind ``stop_gradient``, so their gradient is exactly
zero: with Adam's moments starting at zero (a fresh optimizer in every ``ppo.train`` call), zero gradients
give zero updates, and gradient-norm clipping keeps zeros zero, so the policy's parameters come out of the
warm-up bit-identical (``tests/test_losses.py``) while the value network trains on the same batches, targets
and optimizer settings as later.  The reported ``total_loss`` is the value loss alone, what was minimised.

Brax's ``train`` binds ``ppo_losses.compute_ppo_loss`` (with ``functools.partial``) when it is called, so
replacing the module attribute for the duration of the call is enough; ``installed`` puts it back after.
"""

from __future__ import annotations

import contextlib


def value_only_loss(brax_loss):
    """Brax's PPO loss with the policy's gradient stopped: only the value network learns."""
    import jax

    def loss(params, normalizer_params, data, rng, **kwargs):
        frozen = params.replace(policy=jax.lax.stop_gradient(params.policy))
        _, metrics = brax_loss(frozen, normalizer_params, data, rng, **kwargs)
        return metrics["v_loss"], {**metrics, "total_loss": metrics["v_loss"]}

    return loss


@contextlib.contextmanager
def installed(*, value_only: bool):
    """Brax PPO's loss, changed as asked, for the ``ppo.train`` calls made inside the block."""
    from crane_mjx.learn._brax import ppo_losses

    original = ppo_losses.compute_ppo_loss
    if value_only:
        ppo_losses.compute_ppo_loss = value_only_loss(original)
    try:
        yield
    finally:
        ppo_losses.compute_ppo_loss = original
